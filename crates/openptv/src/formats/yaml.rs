//! PyPTV 0.4's single-file YAML parameter set (`parameters_Run1.yaml`), read into and written
//! from a [`ParameterSet`]. Key names, section order and value types follow PyPTV's
//! `ParameterManager.to_yaml` (PyPTV spec §1.14). Unknown keys and missing required keys are
//! errors naming the file, the line and the key.
//!
//! Flags PyPTV writes as booleans also accept 0/1; the `orient` flags are integers, as
//! PyPTV writes them. Integers are accepted where floats are expected (`X_lay: [-40, 40]`).

use std::path::Path;

mod schema;
use schema::*;

use super::parameter_set::ParameterSet;
use super::pyptv_par::{
    CalOriParams, DumbbellParams, ExamineParams, ManOriCoordinates, ManOriParams,
    MultiPlanesParams, PftVersionParams, ShakingParams, SortgridParams, UnsharpMaskParams,
};
use super::tokens::read_text;
use crate::error::{Error, Result};
use crate::params::{
    Chfield, ControlParams, MultimediaParams, OrientParams, SequenceParams, TargetParams,
    TrackParams, VolumeParams,
};

/// A bool written as `true`/`false` or `0`/`1`.
/// The 1-based line of the first `key:` in `text` (for errors after deserialisation).
fn key_line(text: &str, key: &str) -> usize {
    let pat = format!("{key}:");
    text.lines()
        .position(|l| l.trim_start().starts_with(&pat))
        .map_or(1, |i| i + 1)
}

fn yaml_error(path: &Path, e: &yaml_serde::Error) -> Error {
    let line = e.location().map_or(1, |l| l.line());
    let mut msg = e.to_string();
    if let Some(i) = msg.find(" at line ") {
        msg.truncate(i);
    }
    let expected = if msg.contains("unknown field") {
        "only keys of PyPTV 0.4's parameter schema (docs/formats.md)"
    } else if msg.contains("missing field") {
        "every required key of PyPTV 0.4's parameter schema (docs/formats.md)"
    } else {
        "a PyPTV 0.4 parameter YAML (docs/formats.md)"
    };
    Error::Parse {
        path: path.to_path_buf(),
        line,
        expected: expected.into(),
        found: msg,
    }
}

fn check_len(path: &Path, text: &str, key: &str, len: usize, n: usize) -> Result<()> {
    if len == n {
        return Ok(());
    }
    Err(Error::Parse {
        path: path.to_path_buf(),
        line: key_line(text, key),
        expected: format!("{key} with num_cams ({n}) entries"),
        found: format!("{len} entries"),
    })
}

/// Parses PyPTV 0.4 YAML `text` (the content of `path`).
pub fn parse_yaml(path: &Path, text: &str) -> Result<ParameterSet> {
    let doc: Doc = yaml_serde::from_str(text).map_err(|e| yaml_error(path, &e))?;
    let n = doc.num_cams;
    if n == 0 {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line: key_line(text, "num_cams"),
            expected: "num_cams >= 1".into(),
            found: "0".into(),
        });
    }
    let p = &doc.ptv;
    check_len(path, text, "img_name", p.img_name.len(), n)?;
    check_len(path, text, "img_cal", p.img_cal.len(), n)?;
    check_len(path, text, "base_name", doc.sequence.base_name.len(), n)?;
    let chfield = Chfield::from_code(p.chfield).ok_or_else(|| Error::Parse {
        path: path.to_path_buf(),
        line: key_line(text, "chfield"),
        expected: "ptv.chfield (a C int: 0, 1 or 2)".into(),
        found: p.chfield.to_string(),
    })?;
    let control = ControlParams {
        num_cams: n,
        img_base_names: p.img_name.clone(),
        cal_img_base_names: p.img_cal.clone(),
        hp_flag: p.hp_flag,
        all_cam_flag: p.allcam_flag,
        tiff_flag: p.tiff_flag,
        imx: p.imx,
        imy: p.imy,
        pix_x: p.pix_x,
        pix_y: p.pix_y,
        chfield,
        mm: MultimediaParams {
            n1: p.mmp_n1,
            n2: p.mmp_n2,
            n3: p.mmp_n3,
            d: p.mmp_d,
        },
    };
    control.validate().map_err(|e| Error::Parse {
        path: path.to_path_buf(),
        line: key_line(text, "ptv"),
        expected: "valid ptv parameters".into(),
        found: e.to_string(),
    })?;
    let s = &doc.sequence;
    if s.last < s.first {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line: key_line(text, "last"),
            expected: format!("sequence.last >= sequence.first ({})", s.first),
            found: s.last.to_string(),
        });
    }
    let c = &doc.criteria;
    let t = &doc.targ_rec;
    if t.gvthres.len() > 4 {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line: key_line(text, "gvthres"),
            expected: "targ_rec.gvthres with at most 4 thresholds".into(),
            found: format!("{} entries", t.gvthres.len()),
        });
    }
    let mut gvthres = t.gvthres.clone();
    gvthres.resize(4, 0);
    let tr = &doc.track;
    let multi_planes = match &doc.multi_planes {
        Some(m) if m.n_planes != m.plane_name.len() => {
            return Err(Error::Parse {
                path: path.to_path_buf(),
                line: key_line(text, "n_planes"),
                expected: format!(
                    "n_planes equal to the number of plane_name entries ({})",
                    m.plane_name.len()
                ),
                found: m.n_planes.to_string(),
            })
        }
        Some(m) => Some(MultiPlanesParams {
            plane_name: m.plane_name.clone(),
        }),
        None => None,
    };
    if let Some(m) = &doc.man_ori {
        if m.nr.is_empty() || m.nr.len() % 4 != 0 {
            return Err(Error::Parse {
                path: path.to_path_buf(),
                line: key_line(text, "nr"),
                expected: "man_ori.nr with 4 point numbers per camera".into(),
                found: format!("{} entries", m.nr.len()),
            });
        }
    }
    if let Some(c) = &doc.cal_ori {
        check_len(path, text, "img_ori", c.img_ori.len(), c.img_cal_name.len())?;
    }
    Ok(ParameterSet {
        control,
        splitter: p.splitter,
        negative: p.negative,
        sequence: SequenceParams {
            img_base_names: s.base_name.clone(),
            first: s.first,
            last: s.last,
        },
        criteria: VolumeParams {
            x_lay: c.X_lay,
            zmin_lay: c.Zmin_lay,
            zmax_lay: c.Zmax_lay,
            cn: c.cn,
            cnx: c.cnx,
            cny: c.cny,
            csumg: c.csumg,
            eps0: c.eps0,
            corrmin: c.corrmin,
        },
        targ_rec: TargetParams {
            gvthres,
            discont: t.disco,
            nnmin: t.nnmin,
            nnmax: t.nnmax,
            nxmin: t.nxmin,
            nxmax: t.nxmax,
            nymin: t.nymin,
            nymax: t.nymax,
            sumg_min: t.sumg_min,
            cr_sz: t.cr_sz,
        },
        track: TrackParams {
            dvxmin: tr.dvxmin,
            dvxmax: tr.dvxmax,
            dvymin: tr.dvymin,
            dvymax: tr.dvymax,
            dvzmin: tr.dvzmin,
            dvzmax: tr.dvzmax,
            dangle: tr.angle,
            dacc: tr.dacc,
            add: tr.flagNewParticles,
        },
        cal_ori: doc.cal_ori.map(|c| CalOriParams {
            fixp_name: c.fixp_name,
            img_cal_name: c.img_cal_name,
            img_ori: c.img_ori,
            tiff_flag: c.tiff_flag,
            pair_flag: c.pair_flag,
            chfield: c.chfield,
            cal_splitter: c.cal_splitter,
        }),
        detect_plate: doc.detect_plate.map(|d| TargetParams {
            gvthres: vec![d.gvth_1, d.gvth_2, d.gvth_3, d.gvth_4],
            discont: d.tol_dis,
            nnmin: d.min_npix,
            nnmax: d.max_npix,
            nxmin: d.min_npix_x,
            nxmax: d.max_npix_x,
            nymin: d.min_npix_y,
            nymax: d.max_npix_y,
            sumg_min: d.sum_grey,
            cr_sz: d.size_cross,
        }),
        orient: doc.orient.map(|o| OrientParams {
            useflag: o.pnfo,
            ccflag: o.cc != 0,
            xhflag: o.xh != 0,
            yhflag: o.yh != 0,
            k1flag: o.k1 != 0,
            k2flag: o.k2 != 0,
            k3flag: o.k3 != 0,
            p1flag: o.p1 != 0,
            p2flag: o.p2 != 0,
            scxflag: o.scale != 0,
            sheflag: o.shear != 0,
            interfflag: o.interf != 0,
        }),
        man_ori: doc.man_ori.map(|m| ManOriParams { nr: m.nr }),
        man_ori_coordinates: doc
            .man_ori_coordinates
            .map(|m| ManOriCoordinates { cameras: m.0 }),
        sortgrid: doc.sortgrid.map(|s| SortgridParams { radius: s.radius }),
        dumbbell: doc.dumbbell.map(|d| DumbbellParams {
            eps: d.dumbbell_eps,
            scale: d.dumbbell_scale,
            gradient_descent: d.dumbbell_gradient_descent,
            penalty_weight: d.dumbbell_penalty_weight,
            step: d.dumbbell_step,
            niter: d.dumbbell_niter,
            fixed_camera: d.dumbbell_fixed_camera,
        }),
        shaking: doc.shaking.map(|s| ShakingParams {
            first_frame: s.shaking_first_frame,
            last_frame: s.shaking_last_frame,
            max_num_points: s.shaking_max_num_points,
            max_num_frames: s.shaking_max_num_frames,
        }),
        examine: doc.examine.map(|e| ExamineParams {
            examine_flag: e.Examine_Flag,
            combine_flag: e.Combine_Flag,
        }),
        multi_planes,
        unsharp_mask: doc.unsharp_mask.map(|u| UnsharpMaskParams {
            size: u.size,
            flag: u.flag,
            strength: u.strength,
        }),
        pft_version: doc.pft_version.map(|p| PftVersionParams {
            existing_target: p.Existing_Target,
        }),
        masking: doc.masking,
        plugins: doc.plugins,
    })
}

/// Reads a PyPTV 0.4 YAML parameter file.
pub fn read_yaml(path: &Path) -> Result<ParameterSet> {
    parse_yaml(path, &read_text(path)?)
}

fn to_doc(ps: &ParameterSet) -> Result<Doc> {
    let c = &ps.control;
    let v = &ps.criteria;
    let t = &ps.targ_rec;
    let tr = &ps.track;
    let g = |d: &TargetParams, i: usize| d.gvthres.get(i).copied().unwrap_or(0);
    if t.gvthres.len() > 4 {
        return Err(Error::invalid("targ_rec.gvthres", "at most 4 thresholds"));
    }
    Ok(Doc {
        num_cams: c.num_cams,
        plugins: ps.plugins.clone(),
        cal_ori: ps.cal_ori.as_ref().map(|c| YCalOri {
            chfield: c.chfield,
            fixp_name: c.fixp_name.clone(),
            img_cal_name: c.img_cal_name.clone(),
            img_ori: c.img_ori.clone(),
            pair_flag: c.pair_flag,
            tiff_flag: c.tiff_flag,
            cal_splitter: c.cal_splitter,
        }),
        criteria: YCriteria {
            X_lay: v.x_lay,
            Zmax_lay: v.zmax_lay,
            Zmin_lay: v.zmin_lay,
            cn: v.cn,
            cnx: v.cnx,
            cny: v.cny,
            corrmin: v.corrmin,
            csumg: v.csumg,
            eps0: v.eps0,
        },
        detect_plate: ps.detect_plate.as_ref().map(|d| YDetectPlate {
            gvth_1: g(d, 0),
            gvth_2: g(d, 1),
            gvth_3: g(d, 2),
            gvth_4: g(d, 3),
            max_npix: d.nnmax,
            max_npix_x: d.nxmax,
            max_npix_y: d.nymax,
            min_npix: d.nnmin,
            min_npix_x: d.nxmin,
            min_npix_y: d.nymin,
            size_cross: d.cr_sz,
            sum_grey: d.sumg_min,
            tol_dis: d.discont,
        }),
        dumbbell: ps.dumbbell.map(|d| YDumbbell {
            dumbbell_eps: d.eps,
            dumbbell_gradient_descent: d.gradient_descent,
            dumbbell_niter: d.niter,
            dumbbell_penalty_weight: d.penalty_weight,
            dumbbell_scale: d.scale,
            dumbbell_step: d.step,
            dumbbell_fixed_camera: d.fixed_camera,
        }),
        examine: ps.examine.map(|e| YExamine {
            Combine_Flag: e.combine_flag,
            Examine_Flag: e.examine_flag,
        }),
        man_ori: ps.man_ori.as_ref().map(|m| YManOri { nr: m.nr.clone() }),
        multi_planes: ps.multi_planes.as_ref().map(|m| YMultiPlanes {
            n_planes: m.plane_name.len(),
            plane_name: m.plane_name.clone(),
        }),
        orient: ps.orient.map(|o| YOrient {
            cc: o.ccflag.into(),
            interf: o.interfflag.into(),
            k1: o.k1flag.into(),
            k2: o.k2flag.into(),
            k3: o.k3flag.into(),
            p1: o.p1flag.into(),
            p2: o.p2flag.into(),
            pnfo: o.useflag,
            scale: o.scxflag.into(),
            shear: o.sheflag.into(),
            xh: o.xhflag.into(),
            yh: o.yhflag.into(),
        }),
        pft_version: ps.pft_version.map(|p| YPft {
            Existing_Target: p.existing_target,
        }),
        ptv: YPtv {
            allcam_flag: c.all_cam_flag,
            chfield: c.chfield.code().into(),
            hp_flag: c.hp_flag,
            img_cal: c.cal_img_base_names.clone(),
            img_name: c.img_base_names.clone(),
            imx: c.imx,
            imy: c.imy,
            mmp_d: c.mm.d,
            mmp_n1: c.mm.n1,
            mmp_n2: c.mm.n2,
            mmp_n3: c.mm.n3,
            pix_x: c.pix_x,
            pix_y: c.pix_y,
            tiff_flag: c.tiff_flag,
            splitter: ps.splitter,
            negative: ps.negative,
        },
        sequence: YSequence {
            base_name: ps.sequence.img_base_names.clone(),
            first: ps.sequence.first,
            last: ps.sequence.last,
        },
        shaking: ps.shaking.map(|s| YShaking {
            shaking_first_frame: s.first_frame,
            shaking_last_frame: s.last_frame,
            shaking_max_num_frames: s.max_num_frames,
            shaking_max_num_points: s.max_num_points,
        }),
        sortgrid: ps.sortgrid.map(|s| YSortgrid { radius: s.radius }),
        targ_rec: YTargRec {
            cr_sz: t.cr_sz,
            disco: t.discont,
            gvthres: t.gvthres.clone(),
            nnmax: t.nnmax,
            nnmin: t.nnmin,
            nxmax: t.nxmax,
            nxmin: t.nxmin,
            nymax: t.nymax,
            nymin: t.nymin,
            sumg_min: t.sumg_min,
        },
        track: YTrack {
            angle: tr.dangle,
            dacc: tr.dacc,
            dvxmax: tr.dvxmax,
            dvxmin: tr.dvxmin,
            dvymax: tr.dvymax,
            dvymin: tr.dvymin,
            dvzmax: tr.dvzmax,
            dvzmin: tr.dvzmin,
            flagNewParticles: tr.add,
        },
        man_ori_coordinates: ps
            .man_ori_coordinates
            .as_ref()
            .map(|m| YManOriCoords(m.cameras.clone())),
        masking: ps.masking.clone(),
        unsharp_mask: ps.unsharp_mask.map(|u| YUnsharp {
            flag: u.flag,
            size: u.size,
            strength: u.strength,
        }),
    })
}

/// PyPTV 0.4 YAML text of `ps`.
pub fn format_yaml(ps: &ParameterSet) -> Result<String> {
    yaml_serde::to_string(&to_doc(ps)?)
        .map_err(|e| Error::invalid("parameter set", format!("cannot write YAML: {e}")))
}

/// Writes `ps` as a PyPTV 0.4 YAML file, atomically.
pub fn write_yaml(path: &Path, ps: &ParameterSet) -> Result<()> {
    super::atomic::write_atomic(path, format_yaml(ps)?.as_bytes())
}

/// The side-file text for the YAML-only values of `ps` that differ from PyPTV's defaults,
/// or `None` when there are none.
pub(crate) fn format_extra(ps: &ParameterSet) -> Result<Option<String>> {
    let mut x = Extra {
        plugins: ps.plugins.clone(),
        ..Extra::default()
    };
    if ps.splitter || ps.negative.is_some() {
        x.ptv = Some(ExtraPtv {
            splitter: ps.splitter,
            negative: ps.negative,
        });
    }
    if let Some(c) = ps.cal_ori.as_ref().filter(|c| c.cal_splitter) {
        x.cal_ori = Some(ExtraCalOri {
            cal_splitter: c.cal_splitter,
        });
    }
    if let Some(d) = ps.dumbbell.filter(|d| d.fixed_camera.is_some()) {
        x.dumbbell = Some(ExtraDumbbell {
            dumbbell_fixed_camera: d.fixed_camera,
        });
    }
    if let Some(u) = ps.unsharp_mask.filter(|u| {
        u.flag != UnsharpMaskParams::DEFAULT_FLAG
            || u.strength.to_bits() != UnsharpMaskParams::DEFAULT_STRENGTH.to_bits()
    }) {
        x.unsharp_mask = Some(ExtraUnsharp {
            flag: u.flag,
            strength: u.strength,
        });
    }
    if x.plugins.is_none()
        && x.ptv.is_none()
        && x.cal_ori.is_none()
        && x.dumbbell.is_none()
        && x.unsharp_mask.is_none()
    {
        return Ok(None);
    }
    let body = yaml_serde::to_string(&x)
        .map_err(|e| Error::invalid("parameter set", format!("cannot write YAML: {e}")))?;
    Ok(Some(format!(
        "# Values of PyPTV 0.4's YAML that no legacy .par file holds (written by openptv).\n{body}"
    )))
}

/// Applies a side file (`pyptv_extra.yaml`) read from `path` to `ps`.
pub(crate) fn apply_extra(path: &Path, text: &str, ps: &mut ParameterSet) -> Result<()> {
    let x: Extra = yaml_serde::from_str(text).map_err(|e| yaml_error(path, &e))?;
    let missing = |section: &str| Error::Parse {
        path: path.to_path_buf(),
        line: key_line(text, section),
        expected: format!("a `{section}` section only when the folder has its .par file"),
        found: format!("`{section}` without it"),
    };
    if x.plugins.is_some() {
        ps.plugins = x.plugins;
    }
    if let Some(p) = x.ptv {
        ps.splitter = p.splitter;
        ps.negative = p.negative;
    }
    if let Some(c) = x.cal_ori {
        ps.cal_ori
            .as_mut()
            .ok_or_else(|| missing("cal_ori"))?
            .cal_splitter = c.cal_splitter;
    }
    if let Some(d) = x.dumbbell {
        ps.dumbbell
            .as_mut()
            .ok_or_else(|| missing("dumbbell"))?
            .fixed_camera = d.dumbbell_fixed_camera;
    }
    if let Some(u) = x.unsharp_mask {
        let m = ps
            .unsharp_mask
            .as_mut()
            .ok_or_else(|| missing("unsharp_mask"))?;
        m.flag = u.flag;
        m.strength = u.strength;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn cavity() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity")
    }

    #[test]
    fn reads_pyptv_test_cavity_yaml_like_its_par_folder() {
        let y = read_yaml(&cavity().join("parameters_Run1.yaml")).unwrap();
        let p = ParameterSet::load_dir(&cavity().join("parameters")).unwrap();
        assert_eq!(y.control, p.control);
        assert_eq!(y.sequence, p.sequence);
        assert_eq!(y.criteria, p.criteria);
        assert_eq!(y.targ_rec, p.targ_rec);
        assert_eq!(y.track, p.track);
        assert_eq!(y.man_ori, p.man_ori);
        assert_eq!(y.man_ori_coordinates, p.man_ori_coordinates);
        assert_eq!(y.dumbbell, p.dumbbell);
        assert_eq!(y.multi_planes, p.multi_planes);
        // PyPTV's converter replaced unsharp_mask.par's 12 by its default size 3.
        assert_eq!(y.unsharp_mask.unwrap().size, 3);
        assert_eq!(y.plugins.as_ref().unwrap().available_sequence.len(), 5);
    }

    #[test]
    fn yaml_round_trips_through_text_and_par_folder() {
        for name in ["parameters_Run1.yaml", "parameters_Run1_1.yaml"] {
            let y = read_yaml(&cavity().join(name)).unwrap();
            let text = format_yaml(&y).unwrap();
            assert_eq!(parse_yaml(Path::new("t.yaml"), &text).unwrap(), y);
            let tmp = tempfile::tempdir().unwrap();
            y.save_dir(tmp.path()).unwrap();
            assert!(tmp
                .path()
                .join(super::super::parameter_set::EXTRA_FILE)
                .exists());
            assert_eq!(ParameterSet::load_dir(tmp.path()).unwrap(), y);
        }
    }

    #[test]
    fn unknown_key_names_the_key_file_and_line() {
        let text = read_text(&cavity().join("parameters_Run1.yaml")).unwrap();
        let bad = text.replace("  hp_flag: true\n", "  hp_flag: true\n  hp_flagg: 1\n");
        let e = parse_yaml(Path::new("run.yaml"), &bad)
            .unwrap_err()
            .to_string();
        let line = bad.lines().position(|l| l.contains("hp_flagg")).unwrap() + 1;
        assert!(
            e.starts_with(&format!("run.yaml:{line}: expected only keys")),
            "{e}"
        );
        assert!(e.contains("unknown field `hp_flagg`"), "{e}");
        let bad = text.replace("  eps0: 0.2\n", "");
        let e = parse_yaml(Path::new("run.yaml"), &bad)
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing field `eps0`"), "{e}");
        let bad = text.replace("  - img/cam4.%d\n", "");
        let e = parse_yaml(Path::new("run.yaml"), &bad)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("expected base_name with num_cams (4) entries, found 3"),
            "{e}"
        );
    }
}
