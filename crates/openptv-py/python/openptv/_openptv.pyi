"""Type stubs of the compiled module ``openptv._openptv`` (Rust, PyO3).

Flat value layouts (see ``src/convert.rs``): calibration = 19 floats
``x0 y0 z0 omega phi kappa xh yh cc k1 k2 k3 p1 p2 scx she gx gy gz``; control = 9 floats
``imx imy pix_x pix_y chfield n1 n2 n3 d``; media = 4 floats ``n1 n2 n3 d``; volume =
12 floats ``X_lay[2] Zmin_lay[2] Zmax_lay[2] cn cnx cny csumg eps0 corrmin``.
"""

from os import PathLike
from typing import Any, Sequence, final

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]
_Path = str | PathLike[str]
_Vals = Sequence[float]
_Target = tuple[int, float, float, int, int, int, int, int]

__version__: str
__all__ = [
    "__version__",
    "correct_brown_affine_arr",
    "correspondences_arr",
    "dense_chunk_run",
    "dense_run",
    "dense_setup_run",
    "dense_stitch",
    "distort_brown_affine_arr",
    "distorted_to_flat_arr",
    "epipolar_curve_arr",
    "flat_coords_arr",
    "flat_image_coordinates_arr",
    "flat_to_distorted_arr",
    "FolderLock",
    "format_frame_name",
    "image_coordinates_arr",
    "ipr_default_params",
    "ipr_reconstruct",
    "ipr_run_experiment",
    "match_points_arr",
    "metric_to_pixel_arr",
    "orient_targets",
    "pipeline_sequence",
    "pipeline_track",
    "pixel_to_metric_arr",
    "point_positions_arr",
    "postprocess_table",
    "preprocess_arr",
    "raw_orient_points",
    "read_calibration",
    "read_control_par",
    "read_image_u8",
    "read_links",
    "read_rt_is",
    "read_sequence_par",
    "read_target_par",
    "read_targets",
    "read_track_par",
    "read_view_u8",
    "read_volume_par",
    "result_name",
    "rotation_matrix",
    "run_track_files",
    "short_base",
    "sortgrid_targets",
    "splitter_target_bases",
    "stb_default_params",
    "stb_run",
    "stb_run_experiment",
    "synth_sequence",
    "targ_rec_arr",
    "targets_read_name",
    "targets_write_name",
    "trajectories_table",
    "write_calibration",
    "write_rt_is",
    "write_targets",
]

def pixel_to_metric_arr(inp: _F64, control: _Vals) -> _F64: ...
def metric_to_pixel_arr(inp: _F64, control: _Vals) -> _F64: ...
def correct_brown_affine_arr(inp: _F64, cal: _Vals) -> _F64: ...
def distort_brown_affine_arr(inp: _F64, cal: _Vals) -> _F64: ...
def distorted_to_flat_arr(inp: _F64, cal: _Vals, tol: float) -> _F64: ...
def flat_to_distorted_arr(inp: _F64, cal: _Vals) -> _F64: ...
def flat_image_coordinates_arr(inp: _F64, cal: _Vals, mm: _Vals) -> _F64: ...
def image_coordinates_arr(inp: _F64, cal: _Vals, mm: _Vals) -> _F64: ...
def epipolar_curve_arr(
    image_point: _Vals,
    origin_cam: _Vals,
    project_cam: _Vals,
    num_points: int,
    control: _Vals,
    volume: _Vals,
) -> _F64: ...
def point_positions_arr(
    targets: _F64, mm: _Vals, cals: Sequence[_Vals], volume: _Vals
) -> tuple[_F64, _F64]: ...
def rotation_matrix(omega: float, phi: float, kappa: float) -> list[list[float]]: ...
def sortgrid_targets(
    cal: _Vals, control: _Vals, ref_pts: _F64, targets: Sequence[_Target], eps: float
) -> list[_Target]: ...
def orient_targets(
    cal: _Vals, control: _Vals, ref_pts: _F64, targets: Sequence[_Target], flags: Sequence[str]
) -> tuple[list[float], list[float], list[int], list[float]]: ...
def raw_orient_points(
    cal: _Vals, control: _Vals, ref_pts: _F64, img_pts: _F64
) -> tuple[list[float], bool] | None: ...
def preprocess_arr(
    img: npt.NDArray[np.uint8], filter_hp: int, lowpass_dim: int, chfield: int
) -> npt.NDArray[np.uint8]: ...
def targ_rec_arr(
    img: npt.NDArray[np.uint8],
    tpar: Sequence[int],
    cam: int,
    xmin: int,
    xmax: int,
    ymin: int,
    ymax: int,
) -> list[_Target]: ...
def flat_coords_arr(
    targets: Sequence[_Target], control: _Vals, cal: _Vals, tol: float
) -> list[tuple[int, float, float]]: ...
def correspondences_arr(
    targets: Sequence[Sequence[_Target]],
    flat: Sequence[Sequence[tuple[int, float, float]]],
    cals: Sequence[_Vals],
    control: _Vals,
    all_cam: bool,
    volume: _Vals,
) -> tuple[list[list[int]], list[int]]: ...
def run_track_files(
    control: _Vals,
    volume: _Vals,
    track: _Vals,
    cals: Sequence[_Vals],
    first: int,
    last: int,
    backward: bool,
    result_bases: Sequence[_Path],
    target_bases: Sequence[_Path],
    flatten_tol: float,
) -> tuple[list[tuple[int, int, int, int, int]], int, int]: ...
def write_rt_is(path: _Path, pos: Sequence[_Vals], corres: Sequence[Sequence[int]]) -> None: ...
def read_links(path: _Path, prio: bool = False) -> list[tuple[int, int, float, float, float, int]]: ...
def trajectories_table(
    res_dir: _Path, first: int, last: int, min_len: int = 2, frame_rate: float | None = None
) -> npt.NDArray[np.float64]: ...
def postprocess_table(
    res_dir: _Path,
    first: int,
    last: int,
    min_len: int = 2,
    frame_rate: float | None = None,
    half_window: int | None = None,
    max_half_window: int = 10,
    order: int = 3,
    noise: float | None = None,
    outlier_sigmas: float = 5.0,
    max_gap: int = 0,
    bridge_radius: float = 1.0,
    max_acc: float | None = None,
    max_jerk: float | None = None,
    gradient_radius: float | None = None,
    gradient_min_points: int = 8,
) -> tuple[npt.NDArray[np.float64], float, int]: ...
def read_image_u8(path: _Path) -> npt.NDArray[np.uint8]: ...
def read_view_u8(path: _Path, cam: int, imx: int, imy: int) -> npt.NDArray[np.uint8]: ...
def splitter_target_bases(base: str, n: int) -> list[str]: ...
def read_control_par(path: _Path) -> dict[str, Any]: ...
def read_sequence_par(path: _Path, num_cams: int) -> tuple[list[str], int, int]: ...
def read_volume_par(path: _Path) -> list[float]: ...
def read_track_par(path: _Path) -> tuple[list[float], bool]: ...
def read_target_par(path: _Path) -> tuple[list[int], list[int]]: ...
def read_calibration(ori_file: _Path, add_file: _Path | None = None) -> list[float]: ...
def write_calibration(cal: _Vals, ori_file: _Path, add_file: _Path | None = None) -> None: ...
def read_targets(path: _Path) -> list[_Target]: ...
def write_targets(path: _Path, targs: Sequence[_Target]) -> None: ...
def targets_read_name(base: str, frame: int) -> str: ...
def targets_write_name(base: str, frame: int) -> str: ...
def read_rt_is(path: _Path) -> tuple[list[list[float]], list[list[int]]]: ...
def format_frame_name(base: str, frame: int) -> str: ...
def short_base(base: str) -> str: ...
def result_name(base: str, frame: int) -> str: ...
def ipr_default_params() -> dict[str, Any]: ...
def stb_default_params() -> dict[str, Any]: ...
def ipr_reconstruct(
    images: Sequence[npt.NDArray[np.float32]],
    cals: Sequence[_Vals],
    control: _Vals,
    volume: _Vals,
    params: dict[str, Any] | None = None,
) -> dict[str, Any]: ...
def stb_run(
    frames: Sequence[Sequence[npt.NDArray[np.float32]]],
    cals: Sequence[_Vals],
    control: _Vals,
    volume: _Vals,
    params: dict[str, Any] | None = None,
) -> dict[str, Any]: ...
def ipr_run_experiment(
    exp_dir: _Path,
    first: int | None = None,
    last: int | None = None,
    out: _Path | None = None,
    params: dict[str, Any] | None = None,
) -> dict[int, dict[str, Any]]: ...
def stb_run_experiment(
    exp_dir: _Path,
    first: int | None = None,
    last: int | None = None,
    out: _Path | None = None,
    params: dict[str, Any] | None = None,
) -> dict[str, Any]: ...
def dense_run(
    exp_dir: _Path,
    method: str,
    first: int | None = None,
    last: int | None = None,
    out: _Path | None = None,
    sigma: float | None = None,
    threshold: float | None = None,
    search_px: float | None = None,
    passes: int | None = None,
    self_calibrate: bool = True,
    splitter: bool = False,
) -> dict[str, Any]: ...
def synth_sequence(
    cals: Sequence[_Vals],
    control: _Vals,
    volume: _Vals,
    particles: int,
    frames: int,
    seed: int = 1,
    speed: float | None = None,
) -> tuple[list[list[npt.NDArray[np.uint8]]], list[_F64]]: ...
def match_points_arr(truth: _F64, points_: _F64, tol_mm: float) -> tuple[int, float, list[int]]: ...
def pipeline_sequence(
    exp_dir: _Path, first: int, last: int, out_root: _Path
) -> list[tuple[int, list[int], int]]: ...
def pipeline_track(
    exp_dir: _Path,
    first: int,
    last: int,
    in_root: _Path,
    out_root: _Path,
    backward: bool = True,
) -> tuple[int, int]: ...
def dense_setup_run(
    exp_dir: _Path,
    method: str,
    first: int,
    last: int,
    out: _Path,
    sigma: float | None = None,
    threshold: float | None = None,
    search_px: float | None = None,
    passes: int | None = None,
    self_calibrate: bool = True,
) -> dict[str, Any]: ...
def dense_chunk_run(
    exp_dir: _Path,
    method: str,
    config: str,
    first: int,
    last: int,
    out: _Path,
    passes: int | None = None,
) -> dict[str, Any]: ...
def dense_stitch(
    out: _Path,
    first: int,
    last: int,
    ncams: int,
    chunks: Sequence[_Path],
    tol_mm: float,
    end_margin: int = 1,
    min_len: int = 4,
) -> dict[str, Any]: ...

@final
class FolderLock:
    def __new__(cls, folder: _Path, command: str) -> FolderLock: ...
    def release(self) -> None: ...
    @property
    def held(self) -> bool: ...
