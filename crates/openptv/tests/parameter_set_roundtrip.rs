//! Property tests: any parameter set (random finite numbers, names without whitespace,
//! optional files present or not, YAML-only values) survives `ParameterSet -> YAML ->
//! ParameterSet` and `ParameterSet -> .par folder -> ParameterSet` unchanged.
//! Reference: the values themselves (generated), compared with `==` (bit-exact for f64).

use openptv::formats::parameter_set::{ParameterSet, PluginsParams};
use openptv::formats::pyptv_par::*;
use openptv::formats::yaml;
use openptv::params::*;
use proptest::prelude::*;

/// Names as they appear in parameter files, including YAML's special-looking ones.
fn name() -> impl Strategy<Value = String> {
    prop_oneof![
        "[A-Za-z0-9_./%-]{1,12}",
        Just("---".to_string()),
        Just("true".to_string()),
        Just("1".to_string()),
        Just("null".to_string()),
        Just("%05d".to_string()),
        Just("img/cam1.%d".to_string()),
    ]
}

fn num() -> impl Strategy<Value = f64> {
    prop_oneof![
        -1e6..1e6f64,
        Just(0.012),
        Just(1e-300),
        Just(-1e300),
        Just(1.0 / 3.0)
    ]
}

fn positive() -> impl Strategy<Value = f64> {
    prop_oneof![1e-6..1e3f64, Just(0.0065), Just(1.33)]
}

fn target() -> impl Strategy<Value = TargetParams> {
    (
        prop::collection::vec(any::<i32>(), 4),
        prop::array::uniform9(any::<i32>()),
    )
        .prop_map(|(gvthres, v)| TargetParams {
            gvthres,
            discont: v[0],
            nnmin: v[1],
            nnmax: v[2],
            nxmin: v[3],
            nxmax: v[4],
            nymin: v[5],
            nymax: v[6],
            sumg_min: v[7],
            cr_sz: v[8],
        })
}

fn control() -> impl Strategy<Value = ControlParams> {
    (1usize..=4).prop_flat_map(|n| {
        (
            prop::collection::vec(name(), n),
            prop::collection::vec(name(), n),
            any::<[bool; 3]>(),
            (1usize..5000, 1usize..5000, positive(), positive()),
            0i64..3,
            (positive(), positive(), positive(), 0.0..50f64),
        )
            .prop_map(
                move |(img, cal, f, (imx, imy, px, py), ch, (n1, n2, n3, d))| ControlParams {
                    num_cams: n,
                    img_base_names: img,
                    cal_img_base_names: cal,
                    hp_flag: f[0],
                    all_cam_flag: f[1],
                    tiff_flag: f[2],
                    imx,
                    imy,
                    pix_x: px,
                    pix_y: py,
                    chfield: Chfield::from_code(ch).unwrap(),
                    mm: MultimediaParams { n1, n2, n3, d },
                },
            )
    })
}

fn parameter_set() -> impl Strategy<Value = ParameterSet> {
    let core = (
        control(),
        any::<bool>(),
        prop::option::of(any::<bool>()),
        (-1000i32..1000, 0i32..1000),
        prop::array::uniform12(num()),
        target(),
        (prop::array::uniform8(num()), any::<bool>()),
    );
    let calib = (
        prop::option::of((
            name(),
            prop::collection::vec((name(), name()), 1..5),
            any::<[bool; 3]>(),
            -2i32..3,
        )),
        prop::option::of(target()),
        prop::option::of((0i32..4, any::<[bool; 11]>())),
        prop::option::of(prop::collection::vec(any::<i32>(), 1..5)),
        prop::option::of(prop::collection::vec(prop::array::uniform8(num()), 1..5)),
    );
    let rest = (
        prop::option::of(any::<i32>()),
        prop::option::of((
            prop::array::uniform4(num()),
            any::<[i32; 2]>(),
            prop::option::of(any::<i32>()),
        )),
        prop::option::of(any::<[i32; 4]>()),
        prop::option::of(any::<[bool; 2]>()),
        prop::option::of(prop::collection::vec(name(), 0..4)),
        prop::option::of((any::<i32>(), any::<bool>(), num())),
        prop::option::of(any::<i32>()),
        prop::option::of((any::<bool>(), prop_oneof![name(), Just(String::new())])),
        prop::option::of((prop::collection::vec(name(), 0..3), name())),
    );
    (core, calib, rest).prop_map(|(core, calib, rest)| {
        let (control, splitter, negative, (first, len), v, targ_rec, (t, add)) = core;
        ParameterSet {
            sequence: SequenceParams {
                img_base_names: control.img_base_names.clone(),
                first,
                last: first + len,
            },
            control,
            splitter,
            negative,
            criteria: VolumeParams {
                x_lay: [v[0], v[1]],
                zmin_lay: [v[2], v[3]],
                zmax_lay: [v[4], v[5]],
                cn: v[6],
                cnx: v[7],
                cny: v[8],
                csumg: v[9],
                eps0: v[10],
                corrmin: v[11],
            },
            targ_rec,
            track: TrackParams {
                dvxmin: t[0],
                dvxmax: t[1],
                dvymin: t[2],
                dvymax: t[3],
                dvzmin: t[4],
                dvzmax: t[5],
                dangle: t[6],
                dacc: t[7],
                add,
            },
            cal_ori: calib.0.map(|(fixp, pairs, f, ch)| CalOriParams {
                fixp_name: fixp,
                img_cal_name: pairs.iter().map(|p| p.0.clone()).collect(),
                img_ori: pairs.iter().map(|p| p.1.clone()).collect(),
                tiff_flag: f[0],
                pair_flag: f[1],
                chfield: ch,
                cal_splitter: f[2],
            }),
            detect_plate: calib.1,
            orient: calib.2.map(|(u, f)| OrientParams {
                useflag: u,
                ccflag: f[0],
                xhflag: f[1],
                yhflag: f[2],
                k1flag: f[3],
                k2flag: f[4],
                k3flag: f[5],
                p1flag: f[6],
                p2flag: f[7],
                scxflag: f[8],
                sheflag: f[9],
                interfflag: f[10],
            }),
            man_ori: calib.3.map(|groups| ManOriParams {
                nr: groups
                    .iter()
                    .flat_map(|&g| [g, g ^ 1, g ^ 2, g ^ 3])
                    .collect(),
            }),
            man_ori_coordinates: calib.4.map(|cams| ManOriCoordinates {
                cameras: cams
                    .iter()
                    .map(|c| [[c[0], c[1]], [c[2], c[3]], [c[4], c[5]], [c[6], c[7]]])
                    .collect(),
            }),
            sortgrid: rest.0.map(|radius| SortgridParams { radius }),
            dumbbell: rest.1.map(|(f, i, fixed)| DumbbellParams {
                eps: f[0],
                scale: f[1],
                gradient_descent: f[2],
                penalty_weight: f[3],
                step: i[0],
                niter: i[1],
                fixed_camera: fixed,
            }),
            shaking: rest.2.map(|s| ShakingParams {
                first_frame: s[0],
                last_frame: s[1],
                max_num_points: s[2],
                max_num_frames: s[3],
            }),
            examine: rest.3.map(|e| ExamineParams {
                examine_flag: e[0],
                combine_flag: e[1],
            }),
            multi_planes: rest.4.map(|plane_name| MultiPlanesParams { plane_name }),
            unsharp_mask: rest.5.map(|(size, flag, strength)| UnsharpMaskParams {
                size,
                flag,
                strength,
            }),
            pft_version: rest
                .6
                .map(|existing_target| PftVersionParams { existing_target }),
            masking: rest.7.map(|(mask_flag, mask_base_name)| MaskingParams {
                mask_flag,
                mask_base_name,
            }),
            plugins: rest.8.map(|(avail, sel)| PluginsParams {
                available_tracking: avail.clone(),
                available_sequence: avail,
                selected_tracking: sel.clone(),
                selected_sequence: sel,
            }),
        }
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn yaml_round_trip(ps in parameter_set()) {
        let text = yaml::format_yaml(&ps).unwrap();
        let back = yaml::parse_yaml(std::path::Path::new("p.yaml"), &text).unwrap();
        prop_assert_eq!(back, ps);
    }

    #[test]
    fn par_folder_round_trip(ps in parameter_set()) {
        let tmp = tempfile::tempdir().unwrap();
        ps.save_dir(tmp.path()).unwrap();
        let back = ParameterSet::load_dir(tmp.path()).unwrap();
        prop_assert_eq!(back, ps);
    }
}
