//! The serde mirror of PyPTV 0.4's parameter YAML (field names, order and types as PyPTV's
//! `ParameterManager.to_yaml` writes them) and of openptv's `pyptv_extra.yaml` side file.

use std::collections::BTreeMap;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::formats::parameter_set::PluginsParams;
use crate::formats::pyptv_par::UnsharpMaskParams;

pub(super) fn flag<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<bool, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum F {
        B(bool),
        I(i64),
    }
    Ok(match F::deserialize(d)? {
        F::B(b) => b,
        F::I(i) => i != 0,
    })
}

pub(super) fn is_false(b: &bool) -> bool {
    !*b
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Doc {
    pub(super) num_cams: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) plugins: Option<PluginsParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) cal_ori: Option<YCalOri>,
    pub(super) criteria: YCriteria,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) detect_plate: Option<YDetectPlate>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) dumbbell: Option<YDumbbell>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) examine: Option<YExamine>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) man_ori: Option<YManOri>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) multi_planes: Option<YMultiPlanes>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) orient: Option<YOrient>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) pft_version: Option<YPft>,
    pub(super) ptv: YPtv,
    pub(super) sequence: YSequence,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) shaking: Option<YShaking>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) sortgrid: Option<YSortgrid>,
    pub(super) targ_rec: YTargRec,
    pub(super) track: YTrack,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) man_ori_coordinates: Option<YManOriCoords>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) masking: Option<crate::formats::pyptv_par::MaskingParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) unsharp_mask: Option<YUnsharp>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct YCalOri {
    pub(super) chfield: i32,
    pub(super) fixp_name: String,
    pub(super) img_cal_name: Vec<String>,
    pub(super) img_ori: Vec<String>,
    #[serde(deserialize_with = "flag")]
    pub(super) pair_flag: bool,
    #[serde(deserialize_with = "flag")]
    pub(super) tiff_flag: bool,
    #[serde(default, deserialize_with = "flag")]
    pub(super) cal_splitter: bool,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub(super) struct YCriteria {
    pub(super) X_lay: [f64; 2],
    pub(super) Zmax_lay: [f64; 2],
    pub(super) Zmin_lay: [f64; 2],
    pub(super) cn: f64,
    pub(super) cnx: f64,
    pub(super) cny: f64,
    pub(super) corrmin: f64,
    pub(super) csumg: f64,
    pub(super) eps0: f64,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct YDetectPlate {
    pub(super) gvth_1: i32,
    pub(super) gvth_2: i32,
    pub(super) gvth_3: i32,
    pub(super) gvth_4: i32,
    pub(super) max_npix: i32,
    pub(super) max_npix_x: i32,
    pub(super) max_npix_y: i32,
    pub(super) min_npix: i32,
    pub(super) min_npix_x: i32,
    pub(super) min_npix_y: i32,
    pub(super) size_cross: i32,
    pub(super) sum_grey: i32,
    pub(super) tol_dis: i32,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct YDumbbell {
    pub(super) dumbbell_eps: f64,
    pub(super) dumbbell_gradient_descent: f64,
    pub(super) dumbbell_niter: i32,
    pub(super) dumbbell_penalty_weight: f64,
    pub(super) dumbbell_scale: f64,
    pub(super) dumbbell_step: i32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) dumbbell_fixed_camera: Option<i32>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub(super) struct YExamine {
    #[serde(deserialize_with = "flag")]
    pub(super) Combine_Flag: bool,
    #[serde(deserialize_with = "flag")]
    pub(super) Examine_Flag: bool,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct YManOri {
    pub(super) nr: Vec<i32>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct YMultiPlanes {
    pub(super) n_planes: usize,
    pub(super) plane_name: Vec<String>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct YOrient {
    pub(super) cc: i32,
    pub(super) interf: i32,
    pub(super) k1: i32,
    pub(super) k2: i32,
    pub(super) k3: i32,
    pub(super) p1: i32,
    pub(super) p2: i32,
    pub(super) pnfo: i32,
    pub(super) scale: i32,
    pub(super) shear: i32,
    pub(super) xh: i32,
    pub(super) yh: i32,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub(super) struct YPft {
    pub(super) Existing_Target: i32,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct YPtv {
    #[serde(deserialize_with = "flag")]
    pub(super) allcam_flag: bool,
    pub(super) chfield: i64,
    #[serde(deserialize_with = "flag")]
    pub(super) hp_flag: bool,
    pub(super) img_cal: Vec<String>,
    pub(super) img_name: Vec<String>,
    pub(super) imx: usize,
    pub(super) imy: usize,
    pub(super) mmp_d: f64,
    pub(super) mmp_n1: f64,
    pub(super) mmp_n2: f64,
    pub(super) mmp_n3: f64,
    pub(super) pix_x: f64,
    pub(super) pix_y: f64,
    #[serde(deserialize_with = "flag")]
    pub(super) tiff_flag: bool,
    #[serde(default, deserialize_with = "flag")]
    pub(super) splitter: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) negative: Option<bool>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct YSequence {
    pub(super) base_name: Vec<String>,
    pub(super) first: i32,
    pub(super) last: i32,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct YShaking {
    pub(super) shaking_first_frame: i32,
    pub(super) shaking_last_frame: i32,
    pub(super) shaking_max_num_frames: i32,
    pub(super) shaking_max_num_points: i32,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct YSortgrid {
    pub(super) radius: i32,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct YTargRec {
    pub(super) cr_sz: i32,
    pub(super) disco: i32,
    pub(super) gvthres: Vec<i32>,
    pub(super) nnmax: i32,
    pub(super) nnmin: i32,
    pub(super) nxmax: i32,
    pub(super) nxmin: i32,
    pub(super) nymax: i32,
    pub(super) nymin: i32,
    pub(super) sumg_min: i32,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub(super) struct YTrack {
    pub(super) angle: f64,
    pub(super) dacc: f64,
    pub(super) dvxmax: f64,
    pub(super) dvxmin: f64,
    pub(super) dvymax: f64,
    pub(super) dvymin: f64,
    pub(super) dvzmax: f64,
    pub(super) dvzmin: f64,
    #[serde(deserialize_with = "flag")]
    pub(super) flagNewParticles: bool,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct YUnsharp {
    #[serde(default, deserialize_with = "flag")]
    pub(super) flag: bool,
    pub(super) size: i32,
    #[serde(default = "default_strength")]
    pub(super) strength: f64,
}

pub(super) fn default_strength() -> f64 {
    UnsharpMaskParams::DEFAULT_STRENGTH
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct YPoint {
    pub(super) x: f64,
    pub(super) y: f64,
}

/// `man_ori_coordinates: {camera_0: {point_1: {x, y}, ...}, ...}`.
#[derive(Debug)]
pub(super) struct YManOriCoords(pub(super) Vec<[[f64; 2]; 4]>);

impl Serialize for YManOriCoords {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        struct Cam<'a>(&'a [[f64; 2]; 4]);
        impl Serialize for Cam<'_> {
            fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
                let mut m = s.serialize_map(Some(4))?;
                for (k, p) in self.0.iter().enumerate() {
                    m.serialize_entry(&format!("point_{}", k + 1), &YPoint { x: p[0], y: p[1] })?;
                }
                m.end()
            }
        }
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (i, cam) in self.0.iter().enumerate() {
            m.serialize_entry(&format!("camera_{i}"), &Cam(cam))?;
        }
        m.end()
    }
}

impl<'de> Deserialize<'de> for YManOriCoords {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error as _;
        let map = BTreeMap::<String, BTreeMap<String, YPoint>>::deserialize(d)?;
        let mut cams = vec![None; map.len()];
        for (key, points) in map {
            let i = key
                .strip_prefix("camera_")
                .and_then(|n| n.parse::<usize>().ok())
                .filter(|&i| i < cams.len())
                .ok_or_else(|| {
                    D::Error::custom(format!(
                        "man_ori_coordinates: unknown key `{key}`, expected camera_0 .. camera_{}",
                        cams.len() - 1
                    ))
                })?;
            let mut pts = [[0.0; 2]; 4];
            let mut seen = [false; 4];
            for (pk, p) in points {
                let k = pk
                    .strip_prefix("point_")
                    .and_then(|n| n.parse::<usize>().ok())
                    .filter(|k| (1..=4).contains(k))
                    .ok_or_else(|| {
                        D::Error::custom(format!(
                            "man_ori_coordinates.{key}: unknown key `{pk}`, expected point_1 .. point_4"
                        ))
                    })?;
                pts[k - 1] = [p.x, p.y];
                seen[k - 1] = true;
            }
            if seen.contains(&false) {
                return Err(D::Error::custom(format!(
                    "man_ori_coordinates.{key}: point_1 .. point_4 are required"
                )));
            }
            cams[i] = Some(pts);
        }
        Ok(YManOriCoords(
            cams.into_iter().map(|c| c.unwrap_or_default()).collect(),
        ))
    }
}

/// The side file of a `.par` folder: YAML-only values, in the YAML's own syntax.
#[derive(Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Extra {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) plugins: Option<PluginsParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) ptv: Option<ExtraPtv>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) cal_ori: Option<ExtraCalOri>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) dumbbell: Option<ExtraDumbbell>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) unsharp_mask: Option<ExtraUnsharp>,
}

#[derive(Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ExtraPtv {
    #[serde(default, skip_serializing_if = "is_false")]
    pub(super) splitter: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) negative: Option<bool>,
}

#[derive(Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ExtraCalOri {
    #[serde(default)]
    pub(super) cal_splitter: bool,
}

#[derive(Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ExtraDumbbell {
    #[serde(default)]
    pub(super) dumbbell_fixed_camera: Option<i32>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ExtraUnsharp {
    #[serde(default)]
    pub(super) flag: bool,
    #[serde(default = "default_strength")]
    pub(super) strength: f64,
}
