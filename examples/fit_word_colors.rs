//! Measures the colour words' colours that the naming compares with
//! (`ssr_core::word_colors::WordColors`), writes them to
//! `crates/ssr-core/data/word_colors.json` and records what it measured
//! and tried in `results/fit-word-colors.md`:
//!
//! - **Measured on training scenes**: the shipped detector's colours of
//!   the objects of each seen colour and kind, on training scenes of the
//!   middle task, `on` and `left-of` (seen split only: no render of an
//!   unseen colour enters), clean and under each colour perturbation that
//!   the networks' domain randomisation trains with (lighting, sensor
//!   noise, per-object colour jitter, table colour): per word and kind the
//!   mean CIELAB colour, its spread and the count.
//! - **Chosen on validation scenes**: the lexicon scale (what an unmeasured
//!   word's lexicon distance is multiplied by to compare with a CIELAB
//!   distance). For each candidate, how often the nearest of the eleven
//!   task words is each detection's own colour, on validation scenes of
//!   both splits, clean and under the colour perturbations; among the
//!   candidates right for at least 0.99 of the clean objects of each
//!   split, the one right most often under the perturbations (mean over
//!   both splits), ties to the scale nearest 1.
//!
//! Test episodes and the must-refuse set enter neither: their seeds lie
//! outside the training and validation partitions.
//!
//! ```sh
//! cargo run --release --example fit_word_colors -- [SCENES_PER_SET]
//! ```

#[path = "shared/naming_judge.rs"]
mod naming_judge;

use std::collections::BTreeMap;
use std::fmt::Write as _;

use anyhow::Context;
use naming_judge::{observe_partition, Observed};
use ssr::core::instruction::COLOR_WORDS;
use ssr::core::word_colors::{MeasuredWord, WordColors};
use ssr::core::ObjectKind;
use ssr::pipeline::SegmentingDetector;
use ssr::tabletop::{ColorSplit, Partition, Perturbation};

/// What the colours are measured under (none first).
const TRAINING_ROWS: [(&str, &[Perturbation]); 5] = [
    ("none", &[]),
    ("lighting", &[Perturbation::Lighting]),
    ("color-noise", &[Perturbation::ColorNoise]),
    ("object-colors", &[Perturbation::ObjectColors]),
    ("table-color", &[Perturbation::TableColor]),
];

/// What the scale is chosen on (none first; every perturbation at once
/// as well).
const VALIDATION_ROWS: [(&str, &[Perturbation]); 6] = [
    ("none", &[]),
    ("lighting", &[Perturbation::Lighting]),
    ("color-noise", &[Perturbation::ColorNoise]),
    ("object-colors", &[Perturbation::ObjectColors]),
    ("table-color", &[Perturbation::TableColor]),
    ("all", &Perturbation::ALL),
];

/// Share of detections named right per (split, row).
type Rates<'a> = BTreeMap<(&'a str, &'a str), f64>;

/// Lexicon scales tried.
const SCALES: [f32; 7] = [0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0];

/// Every matched detection of `observed`: its colour, kind and true word.
fn detections(
    observed: &[Observed],
) -> impl Iterator<Item = (&Observed, [f32; 3], ObjectKind, &str)> {
    observed.iter().flat_map(|o| {
        o.detections[0].iter().filter_map(move |(d, t)| {
            let (word, kind) = t.as_ref()?;
            let a = d.appearance?;
            Some((o, a.lab, *kind, word.as_str()))
        })
    })
}

/// Mean and standard deviation of each coordinate.
fn moments(labs: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    let n = labs.len().max(1) as f32;
    let mean = [0, 1, 2].map(|c| labs.iter().map(|x| x[c]).sum::<f32>() / n);
    let sd =
        [0, 1, 2].map(|c| (labs.iter().map(|x| (x[c] - mean[c]).powi(2)).sum::<f32>() / n).sqrt());
    (mean, sd)
}

fn main() -> anyhow::Result<()> {
    let scenes: u64 = match std::env::args().nth(1) {
        Some(a) => a.parse().context("SCENES_PER_SET must be a whole number")?,
        None => 40,
    };
    let detector = [SegmentingDetector::default()];
    let training = observe_partition(
        Partition::Train,
        &[ColorSplit::Seen],
        scenes,
        &TRAINING_ROWS,
        &detector,
    )?;
    let mut by_word: BTreeMap<(&str, ObjectKind), Vec<[f32; 3]>> = BTreeMap::new();
    for (_, lab, kind, word) in detections(&training) {
        by_word.entry((word, kind)).or_default().push(lab);
    }
    let measured: Vec<MeasuredWord> = by_word
        .iter()
        .map(|(&(word, kind), labs)| {
            let (lab, spread) = moments(labs);
            MeasuredWord {
                word: word.to_string(),
                kind,
                lab: lab.map(|v| (v * 100.0).round() / 100.0),
                spread: spread.map(|v| (v * 100.0).round() / 100.0),
                count: labs.len(),
            }
        })
        .collect();

    let validation = observe_partition(
        Partition::Validation,
        &[ColorSplit::Seen, ColorSplit::Unseen],
        scenes,
        &VALIDATION_ROWS,
        &detector,
    )?;
    let source = format!(
        "the shipped detector's colours of the seen colours' objects on {scenes} training scenes per set (middle, on, left-of), clean and under lighting, sensor noise, object colour jitter and table colour (`cargo run --release --example fit_word_colors -- {scenes}`)"
    );
    let colors_at = |scale: f32| WordColors {
        source: source.clone(),
        lexicon_scale: scale,
        measured: measured.clone(),
    };
    // (split, row) -> share of detections whose nearest task word is theirs.
    let rate = |colors: &WordColors| {
        let mut tally: BTreeMap<(&str, &str), (usize, usize)> = BTreeMap::new();
        for (o, lab, kind, word) in detections(&validation) {
            let nearest = COLOR_WORDS
                .iter()
                .filter_map(|&w| colors.distance(lab, kind, w).map(|d| (w, d)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(w, _)| w);
            let t = tally.entry((o.split.name(), o.row)).or_default();
            t.0 += usize::from(nearest == Some(word));
            t.1 += 1;
        }
        tally
            .into_iter()
            .map(|(k, (right, n))| (k, right as f64 / n.max(1) as f64))
            .collect::<BTreeMap<_, _>>()
    };
    let perturbed: Vec<&str> = VALIDATION_ROWS.iter().skip(1).map(|r| r.0).collect();
    let mean_perturbed = |r: &Rates| {
        perturbed
            .iter()
            .flat_map(|row| ["seen", "unseen"].map(|s| r[&(s, *row)]))
            .sum::<f64>()
            / (2 * perturbed.len()) as f64
    };
    let admissible = |r: &Rates| r[&("seen", "none")] >= 0.99 && r[&("unseen", "none")] >= 0.99;
    let lexicon = rate(&WordColors::lexicon_only());
    let tried: Vec<(f32, Rates)> = SCALES.iter().map(|&s| (s, rate(&colors_at(s)))).collect();
    let chosen = tried
        .iter()
        .filter(|(_, r)| admissible(r))
        .max_by(|a, b| {
            mean_perturbed(&a.1)
                .total_cmp(&mean_perturbed(&b.1))
                .then((b.0 - 1.0).abs().total_cmp(&(a.0 - 1.0).abs()))
        })
        .map(|(s, _)| *s)
        .context("no lexicon scale names 0.99 of the clean validation objects of both splits")?;

    let mut out = String::from("# The colour words' measured colours\n\n");
    writeln!(
        out,
        "`cargo run --release --example fit_word_colors -- {scenes}` writes `crates/ssr-core/data/word_colors.json` (`ssr_core::word_colors::WordColors::shipped`).\n\n## Measured on training scenes\n\nThe shipped detector's colours of the seen colours' objects: {scenes} training scenes per set (middle, on, left-of), seen split, each clean and under {}.\n\n| word | kind | mean L, a, b | spread L, a, b | detections |\n|---|---|---|---|---|",
        TRAINING_ROWS.iter().skip(1).map(|r| r.0).collect::<Vec<_>>().join(", ")
    )?;
    for m in &measured {
        writeln!(
            out,
            "| {} | {:?} | {:.1}, {:.1}, {:.1} | {:.1}, {:.1}, {:.1} | {} |",
            m.word,
            m.kind,
            m.lab[0],
            m.lab[1],
            m.lab[2],
            m.spread[0],
            m.spread[1],
            m.spread[2],
            m.count
        )?;
    }
    writeln!(
        out,
        "\n## Lexicon scale, chosen on validation scenes\n\nShare of detections whose nearest of the eleven task words is their own colour, {scenes} validation scenes per set and split (seen / unseen). Admitted: at least 0.99 clean on each split; chosen: the highest mean over the perturbed rows.\n"
    )?;
    write!(out, "| colours | mean perturbed |")?;
    for row in VALIDATION_ROWS.iter().map(|r| r.0) {
        write!(out, " {row} |")?;
    }
    writeln!(out, "\n|---|---|{}", "---|".repeat(VALIDATION_ROWS.len()))?;
    let mut line = |name: String, r: &Rates| -> anyhow::Result<()> {
        write!(out, "| {name} | {:.3} |", mean_perturbed(r))?;
        for row in VALIDATION_ROWS.iter().map(|r| r.0) {
            write!(
                out,
                " {:.3} / {:.3} |",
                r[&("seen", row)],
                r[&("unseen", row)]
            )?;
        }
        writeln!(out)?;
        Ok(())
    };
    line("lexicon alone".into(), &lexicon)?;
    for (s, r) in &tried {
        let mark = if *s == chosen {
            " (chosen)"
        } else if admissible(r) {
            ""
        } else {
            " (not admitted)"
        };
        line(format!("measured, lexicon scale {s}{mark}"), r)?;
    }
    let colors = colors_at(chosen);
    colors.validate()?;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let json = serde_json::to_string_pretty(&colors)? + "\n";
    let data = root.join("crates/ssr-core/data/word_colors.json");
    ssr::core::io::write_atomic(&data, json.as_bytes())?;
    let record = root.join("results/fit-word-colors.md");
    ssr::core::io::write_atomic(&record, out.as_bytes())?;
    println!("{out}");
    eprintln!("wrote {} and {}", data.display(), record.display());
    Ok(())
}
