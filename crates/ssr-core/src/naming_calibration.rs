//! How likely a colour word's nearest group is of that colour, given its
//! naming gap ([`crate::color_match::WordGroup::gap`]): a logistic curve
//! fitted on validation scenes, so that a refusal can say what its
//! distance means ("p = 0.03 that it is green").
//!
//! The gap is how much farther a group lies from the word than from its own
//! nearest colour word; the naming refuses a word whose group's gap exceeds
//! the margin ([`crate::color_match::Naming::margin`]). The calibration
//! turns a gap into the share of validation words with that gap whose group
//! was truly of the word's colour and kind: every colour word of the
//! validation instructions (present on the table) and one task colour
//! absent from each scene, clean and under each colour perturbation
//! (`cargo run --release --example choose_naming`, which records the fit
//! in `results/choose-naming.md`). The share depends on that mix of present
//! and absent words (about three to one); it reports a distance, it does
//! not decide: the margin does.
//!
//! ```
//! use ssr_core::naming_calibration::GapCalibration;
//!
//! let calibration = GapCalibration::shipped();
//! // A word its group names best is almost surely its colour; one far
//! // beyond the margin is almost surely not.
//! assert!(calibration.probability(0.0) > 0.9);
//! assert!(calibration.probability(60.0) < 0.1);
//! assert_eq!(calibration.probability(f32::INFINITY), 0.0);
//! ```

use serde::{Deserialize, Serialize};

/// The probability that a word's group is of the word's colour, a logistic
/// function of the group's naming gap: `1 / (1 + exp((gap - midpoint) /
/// scale))`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GapCalibration {
    /// What the curve was fitted on (scenes, settings, command).
    pub source: String,
    /// The gap at which the probability is one half.
    pub midpoint: f32,
    /// How many gap units the log-odds take to change by one (positive).
    pub scale: f32,
    /// How many (gap, truth) pairs the fit used.
    pub samples: usize,
}

/// The shipped calibration ([`GapCalibration::shipped`]).
const SHIPPED: &str = include_str!("../data/naming_calibration.json");

impl GapCalibration {
    /// The calibration fitted on validation scenes for the shipped naming
    /// (parsed once).
    pub fn shipped() -> &'static Self {
        static SHIPPED_CALIBRATION: std::sync::OnceLock<GapCalibration> =
            std::sync::OnceLock::new();
        SHIPPED_CALIBRATION.get_or_init(|| {
            // The file is written by `choose_naming` and checked by the
            // unit tests below; a parse failure is a build defect.
            #[allow(clippy::expect_used)]
            let calibration: GapCalibration = serde_json::from_str(SHIPPED)
                .expect("crates/ssr-core/data/naming_calibration.json is a GapCalibration");
            calibration
        })
    }

    /// Reads a calibration from JSON, naming what is wrong.
    pub fn from_json(text: &str) -> crate::Result<Self> {
        let calibration: Self = serde_json::from_str(text).map_err(|e| {
            crate::Error::invalid_argument(
                "naming calibration",
                format!("not GapCalibration JSON: {e}"),
            )
        })?;
        calibration.validate()?;
        Ok(calibration)
    }

    /// Checks the midpoint is finite and the scale finite and positive.
    pub fn validate(&self) -> crate::Result<()> {
        if !self.midpoint.is_finite() {
            return Err(crate::Error::invalid_argument(
                "naming calibration midpoint",
                format!("expected a finite gap, found {}", self.midpoint),
            ));
        }
        if !self.scale.is_finite() || self.scale <= 0.0 {
            return Err(crate::Error::invalid_argument(
                "naming calibration scale",
                format!("expected a finite scale above 0, found {}", self.scale),
            ));
        }
        Ok(())
    }

    /// The probability that a group with naming gap `gap` is of the word's
    /// colour (0 for an infinite gap: no group at all).
    pub fn probability(&self, gap: f32) -> f32 {
        if gap.is_nan() {
            return 0.0;
        }
        1.0 / (1.0 + ((gap - self.midpoint) / self.scale).exp())
    }

    /// Fits the curve to `samples`, each a group's gap and whether it was of
    /// its word's colour, by maximum likelihood (Newton's method on the
    /// log-odds' intercept and slope, with a slight ridge so that samples
    /// the curve separates perfectly still give a finite fit). Samples with
    /// an infinite gap (no group) say nothing about the curve and are left
    /// out. Fails without both kinds of sample, or when the fit does not
    /// fall with the gap.
    pub fn fit(samples: &[(f32, bool)], source: impl Into<String>) -> crate::Result<Self> {
        let finite: Vec<(f64, f64)> = samples
            .iter()
            .filter(|(g, _)| g.is_finite())
            .map(|&(g, t)| (f64::from(g), f64::from(u8::from(t))))
            .collect();
        let positives = finite.iter().filter(|(_, t)| *t > 0.5).count();
        if positives == 0 || positives == finite.len() {
            return Err(crate::Error::invalid_argument(
                "naming calibration samples",
                format!(
                    "expected groups of the word's colour and groups not of it, found {positives} \
                     of {} of it",
                    finite.len()
                ),
            ));
        }
        // Log-odds a + b * gap, gaps in tens for conditioning.
        const RIDGE: f64 = 1e-3;
        let (mut a, mut b) = (0.0f64, 0.0f64);
        for _ in 0..100 {
            let (mut ga, mut gb) = (0.0, -RIDGE * b);
            let (mut haa, mut hab, mut hbb) = (0.0, 0.0, RIDGE);
            for &(g, t) in &finite {
                let x = g / 10.0;
                let p = 1.0 / (1.0 + (-(a + b * x)).exp());
                let w = p * (1.0 - p);
                ga += t - p;
                gb += (t - p) * x;
                haa += w;
                hab += w * x;
                hbb += w * x * x;
            }
            let det = haa * hbb - hab * hab;
            if det.abs() < 1e-12 {
                break;
            }
            let da = (hbb * ga - hab * gb) / det;
            let db = (haa * gb - hab * ga) / det;
            a += da;
            b += db;
            if da.abs() + db.abs() < 1e-9 {
                break;
            }
        }
        if b >= 0.0 || !b.is_finite() || !a.is_finite() {
            return Err(crate::Error::invalid_argument(
                "naming calibration samples",
                format!("the fitted log-odds do not fall with the gap (slope {b} per 10)"),
            ));
        }
        let calibration = Self {
            source: source.into(),
            midpoint: (-10.0 * a / b) as f32,
            scale: (-10.0 / b) as f32,
            samples: finite.len(),
        };
        calibration.validate()?;
        Ok(calibration)
    }
}

/// A probability as a refusal prints it: `p = 0.03` (two decimals) from
/// 0.01 up, one significant digit below (`p = 5e-3`), and `p < 1e-6`
/// under that.
///
/// ```
/// use ssr_core::naming_calibration::format_p;
///
/// assert_eq!(format_p(0.031), "p = 0.03");
/// assert_eq!(format_p(0.0049), "p = 5e-3");
/// assert_eq!(format_p(0.0), "p < 1e-6");
/// ```
pub fn format_p(p: f32) -> String {
    if p >= 0.01 {
        format!("p = {p:.2}")
    } else if p >= 1e-6 {
        format!("p = {p:.0e}")
    } else {
        "p < 1e-6".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_calibration_parses_and_falls_with_the_gap() {
        let c = GapCalibration::shipped();
        c.validate().unwrap();
        assert!(c.samples >= 100, "{}", c.samples);
        assert!(c.probability(0.0) > c.probability(15.0));
        assert!(c.probability(15.0) > c.probability(40.0));
    }

    /// Samples drawn from a known curve give it back.
    #[test]
    fn a_fit_recovers_the_curve_its_samples_come_from() {
        let truth = GapCalibration {
            source: String::new(),
            midpoint: 12.0,
            scale: 3.0,
            samples: 0,
        };
        // Deterministic draws: at each gap, the curve's share of true ones.
        let mut samples = Vec::new();
        for step in 0..=60 {
            let gap = step as f32 * 0.5;
            let p = truth.probability(gap);
            for k in 0..200 {
                samples.push((gap, (k as f32 + 0.5) / 200.0 < p));
            }
        }
        samples.push((f32::INFINITY, false));
        let fit = GapCalibration::fit(&samples, "test").unwrap();
        assert!((fit.midpoint - 12.0).abs() < 0.1, "{fit:?}");
        assert!((fit.scale - 3.0).abs() < 0.1, "{fit:?}");
        assert_eq!(fit.samples, 61 * 200);
    }

    #[test]
    fn bad_calibrations_and_samples_are_refused_with_what_is_wrong() {
        let e = GapCalibration::fit(&[(0.0, true), (3.0, true)], "t")
            .unwrap_err()
            .to_string();
        assert!(e.contains("naming calibration samples"), "{e}");
        let e = GapCalibration::fit(&[(0.0, false), (30.0, true)], "t")
            .unwrap_err()
            .to_string();
        assert!(e.contains("do not fall"), "{e}");
        let e = GapCalibration::from_json(r#"{"source":"x","midpoint":1,"scale":0,"samples":1}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("scale"), "{e}");
        let e = GapCalibration::from_json("{}").unwrap_err().to_string();
        assert!(e.contains("naming calibration"), "{e}");
    }
}
