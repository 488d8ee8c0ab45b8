//! `ssr demo --task T` for a task of several moves: the shipped cascade in
//! the closed loop on one test scene, one explanation panel per move and a
//! contact sheet of them all.

use std::path::{Path, PathBuf};

use ssr_core::io::write_rgb_png;
use ssr_core::{HeightmapGrid, RgbImage, View};
use ssr_pipeline::{explanation_panel, PanelInputs, TrainedCascade};
use ssr_tabletop::{execute_on, observe_table, ColorSplit, Task, TaskScene};

/// Plays `task`'s test scene `seed` with `policy`; writes the panel of
/// move k to `<png stem>-move-<k>.png` beside `png`, and the contact sheet
/// of every move to `png`.
pub fn run(
    policy: &TrainedCascade,
    task: Task,
    split: ColorSplit,
    seed: u64,
    index: u64,
    png: &Path,
) -> anyhow::Result<()> {
    let scene = TaskScene::sample(task, split, seed)?;
    let grid = HeightmapGrid::ravens();
    println!(
        "scene: {} {} test seed {index} (three RealSense views fused, every move seen afresh)",
        task.name(),
        split.name()
    );
    println!("instruction: {}", scene.instruction);
    let mut program = ssr_language::read(&scene.instruction)?;
    for (i, step) in program.steps.iter().enumerate() {
        println!("  step {i}: {}", step.describe());
    }
    let mut objects = scene.objects.clone();
    let mut panels: Vec<RgbImage> = Vec::new();
    let mut written: Vec<PathBuf> = Vec::new();
    let stem = png
        .file_stem()
        .map_or_else(|| "panel".into(), |s| s.to_string_lossy().into_owned());
    let dir = png.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| ssr_core::Error::io(dir, e))?;
    for k in 0..scene.move_limit {
        let observation = observe_table(&objects, &scene.instruction, &grid, View::Cameras)?;
        let clock = std::time::Instant::now();
        let decided = policy.decide_next(&observation, &program)?;
        let ms = clock.elapsed().as_secs_f64() * 1e3;
        let (Some(step), Some(d)) = (decided.step, decided.decision) else {
            println!("look {}: done, nothing is left to do ({ms:.0} ms)", k + 1);
            break;
        };
        let a = d.affordance.action;
        println!(
            "move {}: step {step} ({}): pick ({:.3}, {:.3}, {:.3}), place ({:.3}, {:.3}, {:.3}) m, {ms:.0} ms",
            k + 1,
            decided.program.steps[step].describe(),
            a.pick.position.x,
            a.pick.position.y,
            a.pick.position.z,
            a.place.position.x,
            a.place.position.y,
            a.place.position.z,
        );
        let caption = format!("move {}: {}", k + 1, decided.program.steps[step].describe());
        let panel = explanation_panel(&PanelInputs::from_cascade(
            &caption,
            &observation.heightmap,
            &d,
        ));
        let path = dir.join(format!("{stem}-move-{}.png", k + 1));
        write_rgb_png(&path, &panel)?;
        written.push(path);
        panels.push(panel);
        objects = execute_on(&objects, &a)?.objects;
        program = decided.remaining;
    }
    let (met, of) = (scene.goals_met(&objects), scene.goals.len());
    println!(
        "outcome: {} ({met} of {of} goals met, {} moves; the oracle makes {})",
        if scene.succeeded(&objects) {
            "success"
        } else {
            "failure"
        },
        panels.len(),
        scene.plan.len()
    );
    if let Some(sheet) = contact_sheet(&panels, 3) {
        write_rgb_png(png, &sheet)?;
        println!(
            "panels: {} and the contact sheet {}",
            written.len(),
            png.display()
        );
    }
    Ok(())
}

/// The panels side by side, `columns` to a row (black where a row is
/// short); `None` without panels.
fn contact_sheet(panels: &[RgbImage], columns: usize) -> Option<RgbImage> {
    let first = panels.first()?;
    let (h, w) = first.shape();
    let rows = panels.len().div_ceil(columns);
    let cols = columns.min(panels.len());
    let mut sheet = RgbImage::new(rows * h, cols * w, [0, 0, 0]);
    for (i, panel) in panels.iter().enumerate() {
        let (r0, c0) = ((i / columns) * h, (i % columns) * w);
        let (ph, pw) = panel.shape();
        for r in 0..ph.min(h) {
            for c in 0..pw.min(w) {
                sheet[(r0 + r, c0 + c)] = panel[(r, c)];
            }
        }
    }
    Some(sheet)
}
