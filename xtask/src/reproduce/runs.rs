//! Flying the runs: every variant over the map of each run index, in
//! parallel but collected by index (same seed, same bytes), and the
//! per-variant statistics of their final errors.
//!
//! All variants of run `r` share one map (built once).

use std::collections::BTreeMap;
use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

use entropy_image::{Par, Plane};
use motion_model::{Aligner, MemoTransform, TransformMemo};
use nav_scene::{Appearance, Imager, Map};
use nav_sim::{
    AlignerSpec, Ground, ImageMeasure, MapScene, NavError, Pose, Role, RunResult, Scenario, Scene,
    StepStatus, TransformKind, navigate,
};
use rayon::prelude::*;
use serde::Serialize;

use super::variants::{Variant, scenario};
use crate::stats::{Summary, summarise};

/// The paper's claim: "less than 10 m in all three directions".
pub(super) const CLAIM_M: f64 = 10.0;

/// One finished run, as results.json and the CSV record it.
#[derive(Clone, Debug, Serialize)]
pub struct RunRow {
    pub run: usize,
    pub scenario_seed: u64,
    pub map_seed: u64,
    pub status: String,
    pub iterations_flown: usize,
    /// |true − planned| at the end, metres.
    pub final_abs_error_m: [f64; 3],
    pub n_failed_steps: usize,
    pub n_gated_steps: usize,
    pub n_reset_steps: usize,
    /// Reason of the first failed step, if any.
    pub first_failure: Option<String>,
    /// Steps whose estimate the aligner flagged unreliable.
    pub n_unreliable_steps: usize,
    /// The run's NEES and NIS means (filter consistency).
    pub consistency: nav_sim::Consistency,
}

fn row_of(run: usize, scenario: &Scenario, result: &RunResult) -> RunRow {
    let e = result.final_error;
    let map_seed = match &scenario.map {
        nav_sim::MapSpec::Procedural { seed, .. } => *seed,
        nav_sim::MapSpec::Image { .. } | nav_sim::MapSpec::GeoTiff { .. } => 0,
    };
    RunRow {
        run,
        scenario_seed: scenario.seed,
        map_seed,
        status: result.status.name().to_string(),
        iterations_flown: result.iterations_flown,
        final_abs_error_m: [e.dx_m.abs(), e.dy_m.abs(), e.dz_m.abs()],
        n_failed_steps: result.n_failed_steps,
        n_gated_steps: result.n_gated_steps,
        n_reset_steps: result.n_reset_steps,
        first_failure: result.records.iter().find_map(|r| match &r.status {
            StepStatus::EstimateFailed { reason } => Some(reason.clone()),
            _ => None,
        }),
        n_unreliable_steps: result.n_unreliable_steps,
        consistency: result.consistency,
    }
}

/// The reference images of one run at the plan's poses, rendered once and
/// shared by every variant of the run: a reference depends only on the map,
/// the reference imager and the planned pose, which the variants share (they
/// differ in the aligner and the live image's appearance).
///
/// So does a reference's entropy image for every variant with the same
/// transform (`cei`, `cei-photometric`, `cei-paper-lk`, `cei-pyramid-lk`;
/// `iei`, `iei-photometric`, `iei-paper-lk`): one [`TransformMemo`] per such
/// transform over the references computes each at most once per run, on
/// first use, for all of them (exact: it serves only planes equal to a
/// reference bit for bit).
struct References {
    imager: Imager,
    /// Per step: the planned pose and its reference (`None` off the map).
    images: Vec<(Pose, Option<Arc<Plane>>)>,
    /// One memo per transform that two or more of the run's variants share.
    memos: Vec<(AlignerSpec, Arc<TransformMemo>)>,
    /// The live images' sensor noise: the scene's noise seed, the deviates
    /// per image, and per step the deviates of that step, drawn on first use
    /// (every procedural variant of a run has the run's seed and camera, so
    /// all of them draw the same deviates at a step; exact: they are served
    /// only to a scene of that seed and image size).
    noise_seed: u64,
    noise_len: usize,
    noise: Vec<OnceLock<Vec<f32>>>,
}

impl References {
    /// Render the references of run `r` (the first variant's scenario), with
    /// the transform memos of `variants` (the run's procedural ones).
    fn render(scenario: &Scenario, map: &Arc<Map>, variants: &[&Variant]) -> Option<Self> {
        let scene = scenario.scene(Arc::clone(map)).ok()?;
        let plan = scenario.plan().ok()?;
        let images: Vec<(Pose, Option<Arc<Plane>>)> = plan
            .poses()
            .iter()
            .take(scenario.iterations)
            .map(|pose| {
                let image = scene
                    .contains(pose, Role::Reference)
                    .then(|| scene.render(pose, Role::Reference, 0).ok().map(Arc::new));
                (*pose, image.flatten())
            })
            .collect();
        let memos = shared_transforms(variants)
            .into_iter()
            .filter_map(|spec| {
                let transform = spec.transform().ok()?;
                let sources = images.iter().filter_map(|(_, image)| image.clone());
                Some((spec, Arc::new(TransformMemo::new(transform, sources))))
            })
            .collect();
        let side = scene.live.size() as usize;
        Some(Self {
            imager: scene.reference.clone(),
            noise: images.iter().map(|_| OnceLock::new()).collect(),
            images,
            memos,
            noise_seed: scene.seed,
            noise_len: side * side,
        })
    }

    /// The deviates of step `step`'s live-image noise for `scene`, when it
    /// has the run's noise seed and camera size.
    fn noise(&self, scene: &MapScene, step: usize) -> Option<&[f32]> {
        let side = scene.live.size() as usize;
        if scene.seed != self.noise_seed || side * side != self.noise_len {
            return None;
        }
        let deviates = self.noise.get(step)?.get_or_init(|| {
            let mut deviates = Vec::new();
            Appearance::standard_noise_into(scene.noise_seed(step), self.noise_len, &mut deviates);
            deviates
        });
        Some(deviates)
    }

    /// The aligner of `spec`: over the memo of its transform when there is
    /// one (the same estimates, bit for bit), else as the spec builds it.
    fn aligner(&self, spec: &AlignerSpec) -> Result<Box<dyn Aligner>, String> {
        match self.memos.iter().find(|(s, _)| s.same_transform(spec)) {
            Some((_, memo)) => spec
                .build_with_transform(Box::new(MemoTransform::new(Arc::clone(memo))))
                .map_err(|e| e.to_string()),
            None => spec.build().map_err(|e| e.to_string()),
        }
    }
}

/// The transforms (one spec each) that at least two of `variants` use,
/// except the identity (nothing to share: its "transform" is a copy).
fn shared_transforms(variants: &[&Variant]) -> Vec<AlignerSpec> {
    let mut groups: Vec<(AlignerSpec, usize)> = Vec::new();
    for v in variants {
        if v.aligner.transform == TransformKind::Identity {
            continue;
        }
        match groups
            .iter_mut()
            .find(|(s, _)| s.same_transform(&v.aligner))
        {
            Some((_, users)) => *users += 1,
            None => groups.push((v.aligner, 1)),
        }
    }
    groups
        .into_iter()
        .filter(|(_, users)| *users >= 2)
        .map(|(spec, _)| spec)
        .collect()
}

/// A [`MapScene`] that hands out the run's pre-rendered references where
/// the request matches (same imager, the plan's pose of that step), renders
/// live images with the run's shared noise deviates of the step, and
/// renders everything else: the same images, bit for bit.
struct SharedReferences {
    scene: MapScene,
    references: Option<Arc<References>>,
}

impl SharedReferences {
    /// The run's pre-rendered reference for this request, if it has one.
    fn shared_reference(&self, pose: &Pose, role: Role, step: usize) -> Option<&Arc<Plane>> {
        if role == Role::Reference
            && let Some(refs) = &self.references
            && refs.imager == self.scene.reference
            && let Some((planned, Some(image))) = refs.images.get(step)
            && planned == pose
        {
            return Some(image);
        }
        None
    }
}

impl SharedReferences {
    /// A live image with the run's shared noise deviates of the step, when
    /// the request is one (a noisy appearance and shared references).
    fn shared_noise_live(
        &self,
        pose: &Pose,
        role: Role,
        step: usize,
    ) -> Option<Result<Plane, NavError>> {
        if role == Role::Live
            && self.scene.appearance.noise_sigma > 0.0
            && let Some(refs) = &self.references
            && let Some(noise) = refs.noise(&self.scene, step)
        {
            return Some(self.scene.render_live_with_noise(pose, noise));
        }
        None
    }
}

impl Scene for SharedReferences {
    /// The shared reference borrowed, not copied (the memo then finds it by
    /// address).
    fn render_shared(
        &self,
        pose: &Pose,
        role: Role,
        step: usize,
    ) -> Result<std::borrow::Cow<'_, Plane>, NavError> {
        match self.shared_reference(pose, role, step) {
            Some(image) => Ok(std::borrow::Cow::Borrowed(&**image)),
            None => self.render(pose, role, step).map(std::borrow::Cow::Owned),
        }
    }

    /// The shared reference borrowed; a live image with the shared noise
    /// made as by [`SharedReferences::render`]; anything else rendered into
    /// `out` by the scene.
    fn render_shared_into<'a>(
        &'a self,
        pose: &Pose,
        role: Role,
        step: usize,
        out: &'a mut Plane,
    ) -> Result<&'a Plane, NavError> {
        if let Some(image) = self.shared_reference(pose, role, step) {
            return Ok(&**image);
        }
        if let Some(live) = self.shared_noise_live(pose, role, step) {
            *out = live?;
            return Ok(out);
        }
        self.scene.render_shared_into(pose, role, step, out)
    }

    fn render(&self, pose: &Pose, role: Role, step: usize) -> Result<Plane, NavError> {
        if let Some(image) = self.shared_reference(pose, role, step) {
            return Ok(Plane::clone(image));
        }
        if let Some(live) = self.shared_noise_live(pose, role, step) {
            return live;
        }
        self.scene.render(pose, role, step)
    }

    fn contains(&self, pose: &Pose, role: Role) -> bool {
        self.scene.contains(pose, role)
    }
}

fn fly(
    variant: &Variant,
    r: usize,
    ground: Ground,
    references: Option<Arc<References>>,
) -> Result<(Scenario, RunResult), String> {
    let scenario = scenario(variant, r);
    let aligner = match &references {
        Some(refs) => refs.aligner(&variant.aligner)?,
        None => variant.aligner.build().map_err(|e| e.to_string())?,
    };
    let scene = SharedReferences {
        scene: scenario.scene_over(ground).map_err(|e| e.to_string())?,
        references,
    };
    let mut measure = ImageMeasure {
        scene,
        aligner,
        sampling: scenario.sampling(),
        par: Par::Seq,
    };
    let plan = scenario.plan().map_err(|e| e.to_string())?;
    let result =
        navigate(&scenario.loop_config(), &plan, &mut measure).map_err(|e| e.to_string())?;
    Ok((scenario, result))
}

/// The map and world of every real pair, read once (they do not change
/// with the run), by pair name; a pair that cannot be read is an error for
/// each of its runs.
fn real_grounds(variants: &[&Variant]) -> BTreeMap<&'static str, Result<Ground, String>> {
    let mut grounds = BTreeMap::new();
    for v in variants {
        if let Some(pair) = &v.real {
            grounds.entry(pair.pair).or_insert_with(|| {
                scenario(v, 0)
                    .ground(Par::Seq)
                    .map_err(|e| format!("real pair {}: {e}", pair.pair))
            });
        }
    }
    grounds
}

/// Per-variant statistics.
#[derive(Clone, Debug, Serialize)]
pub struct VariantSummary {
    pub variant: Variant,
    pub runs: usize,
    pub completed: usize,
    pub x_m: Option<Summary>,
    pub y_m: Option<Summary>,
    pub z_m: Option<Summary>,
    /// Share of runs that completed within 10 m on all three axes.
    pub share_within_10m: f64,
    pub mean_failed_steps: f64,
    /// Mean NEES and NIS over every run (completed or not) against their
    /// χ² expectation, with the 95 % band of the Monte-Carlo mean.
    pub consistency: Option<nav_sim::MonteCarloConsistency>,
    pub mean_unreliable_steps: f64,
}

pub(super) fn summarise_variant(variant: &Variant, rows: &[RunRow]) -> VariantSummary {
    let completed: Vec<&RunRow> = rows.iter().filter(|r| r.status == "completed").collect();
    let axis = |k: usize| {
        summarise(
            &completed
                .iter()
                .map(|r| r.final_abs_error_m[k])
                .collect::<Vec<_>>(),
        )
    };
    let within = completed
        .iter()
        .filter(|r| r.final_abs_error_m.iter().all(|e| *e <= CLAIM_M))
        .count();
    VariantSummary {
        variant: variant.clone(),
        runs: rows.len(),
        completed: completed.len(),
        x_m: axis(0),
        y_m: axis(1),
        z_m: axis(2),
        share_within_10m: if rows.is_empty() {
            0.0
        } else {
            within as f64 / rows.len() as f64
        },
        mean_failed_steps: if rows.is_empty() {
            0.0
        } else {
            rows.iter().map(|r| r.n_failed_steps as f64).sum::<f64>() / rows.len() as f64
        },
        consistency: nav_sim::monte_carlo_consistency(rows.iter().map(|r| &r.consistency)).ok(),
        mean_unreliable_steps: if rows.is_empty() {
            0.0
        } else {
            rows.iter()
                .map(|r| r.n_unreliable_steps as f64)
                .sum::<f64>()
                / rows.len() as f64
        },
    }
}

/// The rows of every run, by variant name.
pub(super) type RowsByVariant = BTreeMap<String, Vec<RunRow>>;
/// The results of run 0 (the default seeds), by variant name.
pub(super) type DefaultSeedRuns = BTreeMap<String, RunResult>;

/// What flying one variant over one run index gave (what a shard's partial
/// stores per pair: `merge` hands it back to [`collect`] unchanged).
pub(super) type Flown = Result<(Scenario, RunResult), String>;

/// Fly the pairs `pairs` of the run-major numbering `k = r · variants + v`
/// (all of them: `0..runs · variants`; a shard: its block), with a progress
/// bar on stderr; gives one entry per pair, in order.
pub(super) fn fly_pairs(variants: &[Variant], pairs: Range<usize>) -> Result<Vec<Flown>, String> {
    let n_variants = variants.len();
    if n_variants == 0 || pairs.is_empty() {
        return Ok(Vec::new());
    }
    let progress = indicatif::ProgressBar::new(pairs.len() as u64);
    progress.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} runs  {per_sec}  left {eta}",
        )
        .map_err(|e| e.to_string())?
        .progress_chars("=> "),
    );
    let done = AtomicUsize::new(0);
    let runs = pairs.start / n_variants..pairs.end.div_ceil(n_variants);
    // the variants this block flies (all of them once it spans a run)
    let flown_variants: Vec<&Variant> = (pairs.start..pairs.end.min(pairs.start + n_variants))
        .map(|k| &variants[k % n_variants])
        .collect();
    let grounds = real_grounds(&flown_variants);
    let timing = std::env::var_os("BEENAV_REPRODUCE_TIMING")
        .map(|_| std::sync::Mutex::new(BTreeMap::<String, u64>::new()));
    // the thread's CPU time now, when timing
    let now = || timing.as_ref().and_then(|_| thread_cpu_ns());
    // add this thread's CPU time since `before` to `key`'s total
    let record = |key: &str, before: Option<u64>| {
        if let (Some(timing), Some(before), Some(after)) = (&timing, before, thread_cpu_ns())
            && let Ok(mut t) = timing.lock()
        {
            *t.entry(key.to_string()).or_insert(0) += after.saturating_sub(before);
        }
    };
    // Per run index: build its map once (when a procedural variant needs
    // it), fly the block's variants over it; real variants share the
    // grounds read once above.
    let flown: Vec<Vec<Flown>> = runs
        .into_par_iter()
        .map(|r| {
            let first = pairs.start.max(r * n_variants) - r * n_variants;
            let last = pairs.end.min((r + 1) * n_variants) - r * n_variants;
            let these = &variants[first..last];
            let procedural = these.iter().any(|v| v.real.is_none());
            let setup_before = now();
            let map = if procedural {
                match scenario(&variants[0], r).procedural_map(Par::Seq) {
                    Ok(Some(map)) => Ok(Arc::new(map)),
                    Ok(None) => Err("the paper scenario has no procedural map".to_string()),
                    Err(e) => Err(e.to_string()),
                }
            } else {
                Err("no procedural map".to_string())
            };
            let procedural_variants: Vec<&Variant> =
                these.iter().filter(|v| v.real.is_none()).collect();
            let references = map
                .as_ref()
                .ok()
                .and_then(|map| {
                    References::render(&scenario(&variants[0], r), map, &procedural_variants)
                })
                .map(Arc::new);
            record("(map + references)", setup_before);
            these
                .par_iter()
                .map(|v| {
                    let cpu_before = now();
                    let result = match &v.real {
                        Some(pair) => match grounds.get(pair.pair) {
                            Some(Ok(ground)) => fly(v, r, ground.clone(), None),
                            Some(Err(e)) => Err(e.clone()),
                            None => Err(format!("no ground for the real pair {}", pair.pair)),
                        },
                        None => match &map {
                            Ok(map) => fly(v, r, Ground::from(Arc::clone(map)), references.clone()),
                            Err(e) => Err(e.clone()),
                        },
                    };
                    record(&v.name, cpu_before);
                    done.fetch_add(1, Ordering::Relaxed);
                    progress.inc(1);
                    result
                })
                .collect()
        })
        .collect();
    progress.finish_and_clear();
    if let Some(timing) = timing
        && let Ok(t) = timing.into_inner()
    {
        print_timing(&t);
    }
    Ok(flown.into_iter().flatten().collect())
}

/// The calling thread's CPU time so far, ns (Linux's
/// `/proc/thread-self/schedstat`; `None` elsewhere).
fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// With `BEENAV_REPRODUCE_TIMING` set: the CPU time each variant's runs
/// took (the flight only), and the run indices' maps and shared references,
/// on stderr, largest first.
fn print_timing(cpu_ns: &BTreeMap<String, u64>) {
    let total: u64 = cpu_ns.values().sum();
    let mut rows: Vec<(&str, u64)> = cpu_ns.iter().map(|(k, v)| (k.as_str(), *v)).collect();
    rows.sort_by_key(|&(_, ns)| std::cmp::Reverse(ns));
    eprintln!(
        "reproduce timing: {:.1} CPU s in the flights",
        total as f64 * 1e-9
    );
    for (name, ns) in rows {
        eprintln!(
            "  {name:<28} {:8.2} s {:5.1} %",
            ns as f64 * 1e-9,
            100.0 * ns as f64 / total.max(1) as f64
        );
    }
}

/// The rows of every variant by name, and the results of run 0 (the
/// default seeds) by variant name, from every pair in run-major order; the
/// first failed run is an error.
pub(super) fn collect(
    variants: &[Variant],
    flown: Vec<Flown>,
) -> Result<(RowsByVariant, DefaultSeedRuns), String> {
    let mut rows: BTreeMap<String, Vec<RunRow>> = BTreeMap::new();
    let mut run0: BTreeMap<String, RunResult> = BTreeMap::new();
    for (k, result) in flown.into_iter().enumerate() {
        let (r, v) = (k / variants.len(), &variants[k % variants.len()]);
        let (scenario, result) = result.map_err(|e| format!("variant {} run {r}: {e}", v.name))?;
        rows.entry(v.name.clone())
            .or_default()
            .push(row_of(r, &scenario, &result));
        if r == 0 {
            run0.insert(v.name.clone(), result);
        }
    }
    Ok((rows, run0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::variants::variants;

    /// The procedural variants share two transforms: the paper's CEI (cei,
    /// cei-paper-lk, cei-pyramid-lk, cei-photometric) and IEI (iei,
    /// iei-paper-lk, iei-photometric); the no-floor and histogram ones and
    /// the identity have nothing to share.
    #[test]
    fn the_procedural_variants_share_the_cei_and_the_iei() {
        let all = variants();
        let procedural: Vec<&Variant> = all.iter().filter(|v| v.real.is_none()).collect();
        let shared = shared_transforms(&procedural);
        assert_eq!(shared.len(), 2);
        let users = |spec: &AlignerSpec| {
            procedural
                .iter()
                .filter(|v| v.aligner.same_transform(spec))
                .map(|v| v.name.as_str())
                .collect::<Vec<_>>()
        };
        assert_eq!(
            users(&shared[0]),
            ["cei", "cei-paper-lk", "cei-pyramid-lk", "cei-photometric"]
        );
        assert_eq!(
            users(&shared[1]),
            ["iei", "iei-paper-lk", "iei-photometric"]
        );
    }

    /// Flown over the run's shared references and transform memos, a
    /// variant's run is the plain run bit for bit (Debug prints every f64
    /// exactly).
    #[test]
    fn shared_references_and_memos_fly_the_plain_runs() {
        let all = variants();
        let these: Vec<&Variant> = all
            .iter()
            .filter(|v| ["cei", "cei-paper-lk", "iei-photometric"].contains(&v.name.as_str()))
            .collect();
        let r = 1;
        let map = Arc::new(
            scenario(these[0], r)
                .procedural_map(Par::Seq)
                .unwrap()
                .unwrap(),
        );
        let references =
            Arc::new(References::render(&scenario(these[0], r), &map, &these).unwrap());
        assert_eq!(references.memos.len(), 1);
        for v in &these {
            let ground = || Ground::from(Arc::clone(&map));
            let shared = fly(v, r, ground(), Some(Arc::clone(&references))).unwrap();
            let plain = fly(v, r, ground(), None).unwrap();
            assert_eq!(
                format!("{:?}", shared.1),
                format!("{:?}", plain.1),
                "{}",
                v.name
            );
        }
        let (_, memo) = &references.memos[0];
        assert!(memo.computed() > 0);
    }
}
