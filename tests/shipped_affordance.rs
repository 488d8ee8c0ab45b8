//! The affordance weights shipped in `weights/cliport-oracle` (written by
//! `ssr train affordance`, see the README) load as an `AffordanceModel`
//! and still act well with the oracle attention map.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::Path;

use candle_core::Device;
use ssr::affordance::{AffordancePolicy, AttentionSource, TrainedAffordance};
use ssr::tabletop::{run_episodes, ColorSplit, Partition, SeedRange, View};

#[test]
fn the_shipped_oracle_affordance_network_picks_and_places() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/cliport-oracle");
    let model = TrainedAffordance::load(&dir, &Device::Cpu).unwrap();
    assert_eq!(model.meta.attention(), AttentionSource::Oracle);
    let mut policy = AffordancePolicy {
        model,
        attention: AttentionSource::Oracle,
    };
    let seeds = SeedRange::new(Partition::Test, 0, 30).unwrap();
    let report = run_episodes(
        &mut policy,
        ColorSplit::Seen,
        seeds,
        View::TopDown,
        &mut |_| {},
    )
    .unwrap();
    assert!(report.success_010 >= SHIPPED_FLOOR, "{report:?}");
}

/// Under the 0.867 (26 of 30) these episodes gave when the weights were
/// shipped (0.92 on the first 100).
const SHIPPED_FLOOR: f64 = 0.80;
