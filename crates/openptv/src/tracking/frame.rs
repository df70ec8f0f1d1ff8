//! The tracker's frames: the in-memory sequence ([`FrameData`], what the result files hold)
//! and liboptv's 4-slot frame ring ([`Ring`], what the tracker works on).
//!
//! liboptv reads a frame into a ring slot from text files and writes it back from the slot;
//! here the same happens between [`FrameData`] and a slot, in memory. Slots are reused
//! without clearing, like liboptv's buffers, so that the documented quirks (stale targets
//! of an unreadable frame, stale look-ahead frames) come out identical.

use crate::target::Target;
use crate::vec3::Vec3;

use super::candidates::MAX_CAMS;

/// liboptv's `PREV_NONE`.
pub const PREV_NONE: i32 = -1;
/// liboptv's `NEXT_NONE`.
pub const NEXT_NONE: i32 = -2;
/// liboptv's `PRIO_DEFAULT`: the priority of a particle created by the tracker.
pub const PRIO_DEFAULT: i32 = 2;
/// Priority of a particle read without an `added` file.
pub const PRIO_READ: i32 = 4;
/// Initial `finaldecis` (liboptv's 1000000.0).
pub const FINALDECIS_INIT: f32 = 1_000_000.0;

/// A 3D particle of one frame, as the `rt_is` / `ptv_is` / `added` files store it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Particle {
    /// Position, world mm.
    pub pos: Vec3,
    /// Per camera (4 slots): index of the target in that camera's list, or -1.
    pub corres: [i32; MAX_CAMS],
    /// Row of the linked particle in the previous frame, or [`PREV_NONE`].
    pub prev: i32,
    /// Row of the linked particle in the next frame, or [`NEXT_NONE`].
    pub next: i32,
    /// Priority column of `added` (4 when read without links, 2 when created).
    pub prio: i32,
}

/// One frame of the sequence in memory: what liboptv keeps in `rt_is.N`, `ptv_is.N`,
/// `added.N` and the `_targets` files of frame N.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameData {
    /// Frame number.
    pub frame: i32,
    /// The particles (rows of `rt_is`).
    pub particles: Vec<Particle>,
    /// liboptv could not read this frame: its `rt_is` held no record (header `0`, or `-1`
    /// as liboptv itself writes such a frame). liboptv then keeps the targets of the
    /// previous occupant of the ring slot and writes the frame with a `-1` header.
    pub unreadable: bool,
    /// Per camera: the targets (y-sorted, as the sequence step writes them).
    pub targets: Vec<Vec<Target>>,
}

impl FrameData {
    /// The header liboptv writes: the particle count, or -1 for an unreadable frame.
    pub fn header(&self) -> i64 {
        if self.unreadable {
            -1
        } else {
            self.particles.len() as i64
        }
    }
}

/// liboptv's `P` (path info) in a ring slot.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PathInfo {
    pub x: Vec3,
    pub prev: i32,
    pub next: i32,
    pub prio: i32,
    /// Link candidates (liboptv's `decis` / `linkdecis`): fitness (f32, as liboptv's
    /// `fitness_t`) and particle index.
    pub links: Vec<(f32, i32)>,
    pub finaldecis: f32,
    pub corres: [i32; MAX_CAMS],
}

impl PathInfo {
    /// calloc'd memory: all zero.
    pub(crate) fn zeroed() -> Self {
        PathInfo {
            x: [0.0; 3],
            prev: 0,
            next: 0,
            prio: 0,
            links: Vec::new(),
            finaldecis: 0.0,
            corres: [0; MAX_CAMS],
        }
    }

    #[inline]
    pub(crate) fn inlist(&self) -> usize {
        self.links.len()
    }

    /// liboptv's `register_link_candidate` (no POSI bound: a Vec).
    #[inline]
    pub(crate) fn register(&mut self, fitness: f64, cand: i32) {
        self.links.push((fitness as f32, cand));
    }

    fn reset_transient(&mut self) {
        self.links.clear();
        self.finaldecis = FINALDECIS_INIT;
    }
}

/// One ring slot: liboptv's `frame`. `parts` may be longer than `num_parts` (stale rows of
/// earlier occupants, as in liboptv's reused buffers).
#[derive(Debug, Clone)]
pub(crate) struct Slot {
    pub num_parts: i32,
    pub parts: Vec<PathInfo>,
    pub targets: Vec<Vec<Target>>,
    /// Per camera: targets sorted by y (what liboptv's searches assume).
    pub sorted: Vec<bool>,
    /// Per camera: the targets in use (kept in step with `tnr`).
    pub used: Vec<super::candidates::UsedTargets>,
    /// Per camera: cells that may hold unused targets (a superset as targets get used).
    pub unused: Vec<super::candidates::UnusedCells>,
}

impl Slot {
    /// Recomputes [`Slot::sorted`], [`Slot::used`] and [`Slot::unused`] from the targets
    /// (image `imx` x `imy` pixels), the cameras in parallel.
    pub(crate) fn refresh_sorted(&mut self, imx: usize, imy: usize) {
        use rayon::prelude::*;
        type Cam = (
            bool,
            super::candidates::UsedTargets,
            super::candidates::UnusedCells,
        );
        let per_cam = |t: &Vec<Target>| -> Cam {
            (
                t.windows(2).all(|w| w[0].y <= w[1].y),
                super::candidates::UsedTargets::new(t, imx, imy),
                super::candidates::UnusedCells::new(t, imx, imy),
            )
        };
        // Splitting pays only for real frames (tens of microseconds per camera).
        let n: usize = self.targets.iter().map(Vec::len).sum();
        let cams: Vec<Cam> = if n >= 512 {
            self.targets.par_iter().map(per_cam).collect()
        } else {
            self.targets.iter().map(per_cam).collect()
        };
        self.sorted.clear();
        self.used.clear();
        self.unused.clear();
        for (s, u, un) in cams {
            self.sorted.push(s);
            self.used.push(u);
            self.unused.push(un);
        }
    }

    fn new(num_cams: usize) -> Self {
        Slot {
            num_parts: 0,
            parts: Vec::new(),
            targets: vec![Vec::new(); num_cams],
            sorted: vec![true; num_cams],
            used: vec![Default::default(); num_cams],
            unused: vec![Default::default(); num_cams],
        }
    }

    /// An empty stand-in while the real slot is borrowed out of the ring.
    pub(crate) fn placeholder() -> Self {
        Slot {
            num_parts: 0,
            parts: Vec::new(),
            targets: Vec::new(),
            sorted: Vec::new(),
            used: Vec::new(),
            unused: Vec::new(),
        }
    }

    /// Number of live particles (0 for an unreadable frame's -1).
    #[inline]
    pub(crate) fn len(&self) -> usize {
        self.num_parts.max(0) as usize
    }

    /// The row `i` as liboptv would read it (zeroed memory past anything ever written;
    /// `i < 0` cannot occur with well-formed input and also reads as zeroed).
    #[inline]
    pub(crate) fn x(&self, i: i32) -> Vec3 {
        usize::try_from(i)
            .ok()
            .and_then(|i| self.parts.get(i))
            .map_or([0.0; 3], |p| p.x)
    }

    /// Mutable row `i`, extending zeroed memory as needed; `None` for a negative index.
    pub(crate) fn part_mut(&mut self, i: i32) -> Option<&mut PathInfo> {
        let i = usize::try_from(i).ok()?;
        if i >= self.parts.len() {
            self.parts.resize(i + 1, PathInfo::zeroed());
        }
        Some(&mut self.parts[i])
    }

    /// Read-only row `i` (zeroed when never written).
    pub(crate) fn part(&self, i: i32) -> PathInfo {
        usize::try_from(i)
            .ok()
            .and_then(|i| self.parts.get(i))
            .cloned()
            .unwrap_or_else(PathInfo::zeroed)
    }

    /// liboptv's `read_frame` from memory. `read_links`: take prev/next/prio from the data
    /// (`ptv_is`/`added`), else -1/-2/4. `empty_as_unreadable`: liboptv's quirk for frames
    /// without records (returns before reading the targets, `num_parts = -1`).
    pub(crate) fn load(
        &mut self,
        data: &FrameData,
        read_links: bool,
        empty_as_unreadable: bool,
        dims: (usize, usize),
    ) {
        self.load_with(data, read_links, empty_as_unreadable, dims, |slot, data| {
            for (cam, t) in slot.iter_mut().enumerate() {
                t.clear();
                if let Some(src) = data.targets.get(cam) {
                    t.extend_from_slice(src);
                }
            }
        });
    }

    /// [`Slot::load`], moving the targets out of `data` instead of copying them (`data`'s
    /// target lists are left empty where they were taken; an unreadable frame's are not
    /// read, as in `load`). For a frame the tracker later replaces by [`Slot::store`].
    pub(crate) fn load_taking(
        &mut self,
        data: &mut FrameData,
        read_links: bool,
        empty_as_unreadable: bool,
        dims: (usize, usize),
    ) {
        let mut targets = std::mem::take(&mut data.targets);
        self.load_with(data, read_links, empty_as_unreadable, dims, |slot, _| {
            for (cam, t) in slot.iter_mut().enumerate() {
                t.clear();
                if let Some(src) = targets.get_mut(cam) {
                    std::mem::swap(t, src);
                }
            }
        });
        data.targets = targets;
    }

    fn load_with(
        &mut self,
        data: &FrameData,
        read_links: bool,
        empty_as_unreadable: bool,
        (imx, imy): (usize, usize),
        fill_targets: impl FnOnce(&mut Vec<Vec<Target>>, &FrameData),
    ) {
        let unreadable = data.unreadable || (empty_as_unreadable && data.particles.is_empty());
        if unreadable && empty_as_unreadable {
            // read_path_frame initialised row 0's transient fields before failing.
            let p0 = self.part_mut(0).expect("index 0");
            if !read_links {
                p0.prev = PREV_NONE;
                p0.next = NEXT_NONE;
                p0.prio = PRIO_READ;
            }
            p0.reset_transient();
            self.num_parts = -1;
            return;
        }
        for (i, p) in data.particles.iter().enumerate() {
            let slot = self.part_mut(i as i32).expect("non-negative");
            slot.x = p.pos;
            slot.corres = p.corres;
            if read_links {
                slot.prev = p.prev;
                slot.next = p.next;
                slot.prio = p.prio;
            } else {
                slot.prev = PREV_NONE;
                slot.next = NEXT_NONE;
                slot.prio = PRIO_READ;
            }
            slot.reset_transient();
        }
        self.num_parts = data.particles.len() as i32;
        fill_targets(&mut self.targets, data);
        self.refresh_sorted(imx, imy);
    }

    /// liboptv's `write_frame` into memory.
    pub(crate) fn store(&self, frame: i32) -> FrameData {
        let particles = self.parts[..self.len()]
            .iter()
            .map(|p| Particle {
                pos: p.x,
                corres: p.corres,
                prev: p.prev,
                next: p.next,
                prio: p.prio,
            })
            .collect();
        FrameData {
            frame,
            particles,
            unreadable: self.num_parts < 0,
            targets: self.targets.clone(),
        }
    }

    /// liboptv's `add_particle`: appends a particle at `pos` (world mm) using, per camera,
    /// the target `cand[cam]` (or [`super::candidates::PT_UNUSED`]); marks those targets as
    /// used by the new particle. On an unreadable frame (`num_parts == -1`) liboptv writes
    /// row -1 (outside its buffer) and the particle is lost; reproduced by not storing it.
    pub(crate) fn add_particle(&mut self, pos: Vec3, cand: &[i32; MAX_CAMS], num_cams: usize) {
        let n = self.num_parts;
        // Columns of cameras beyond num_cams keep the slot's old content, as in liboptv.
        let mut corres = self.part(n).corres;
        for cam in 0..num_cams {
            corres[cam] = -1;
            let ix = cand[cam];
            if ix != super::candidates::PT_UNUSED {
                if let Some(t) = usize::try_from(ix)
                    .ok()
                    .and_then(|ix| self.targets[cam].get_mut(ix))
                {
                    t.tnr = n;
                    if n != -1 {
                        self.used[cam].insert(ix as usize, t.x, t.y, n);
                    } else if let Some(u) = self.unused.get_mut(cam) {
                        // tnr = -1: the target is (still) unused.
                        u.mark(t.x, t.y);
                    }
                }
                corres[cam] = ix;
            }
        }
        if let Some(p) = self.part_mut(n) {
            p.x = pos;
            p.prev = PREV_NONE;
            p.next = NEXT_NONE;
            p.prio = PRIO_DEFAULT;
            p.corres = corres;
            p.reset_transient();
        }
        self.num_parts += 1;
    }
}

/// liboptv's frame ring (`framebuf_base`): `buf[k]` is `slots[(start + k) % len]`.
#[derive(Debug, Clone)]
pub(crate) struct Ring {
    pub slots: Vec<Slot>,
    start: usize,
}

impl Ring {
    pub(crate) fn new(len: usize, num_cams: usize) -> Self {
        Ring {
            slots: (0..len).map(|_| Slot::new(num_cams)).collect(),
            start: 0,
        }
    }

    #[inline]
    pub(crate) fn idx(&self, k: usize) -> usize {
        (self.start + k) % self.slots.len()
    }

    #[inline]
    pub(crate) fn buf(&self, k: usize) -> &Slot {
        &self.slots[self.idx(k)]
    }

    #[inline]
    pub(crate) fn buf_mut(&mut self, k: usize) -> &mut Slot {
        let i = self.idx(k);
        &mut self.slots[i]
    }

    /// `fb_next`.
    pub(crate) fn next(&mut self) {
        self.start = (self.start + 1) % self.slots.len();
    }

    /// `fb_prev`.
    pub(crate) fn prev(&mut self) {
        let n = self.slots.len();
        self.start = (self.start + n - 1) % n;
    }
}
