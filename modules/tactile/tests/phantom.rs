//! An untouched pad must report no contact: an hour of the simulated DSAMOD-6's noise-only
//! frames (the robot system's pad, default noise sigma 8 and threshold 40) through image
//! processing, tracking and symbol assembly. Run with `--nocapture` for the false-alarm
//! figures: the noise model's and the blips measured over the threshold.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use mca_tactile::synth::Variation;
use mca_tactile::*;

/// Simulated seconds per seed; two seeds make an hour.
const SECONDS: u64 = 1800;
const SEEDS: [u64; 2] = [1, 2];

#[test]
fn an_hour_of_noise_gives_no_contact() {
    let config = SimConfig::default();
    let image = ImageParams::default();
    let tracker_params = TrackerParams::default();
    let (mut blips, mut frames, mut reported, mut touch_downs, mut symbols) = (0, 0, 0, 0, 0);
    for seed in SEEDS {
        let mut pad = Pad::new(SimConfig { seed, ..config }, Variation::default());
        let mut extractor = ContactExtractor::new();
        let mut tracker = Tracker::new(tracker_params);
        let mut assembler = SymbolAssembler::new(AssemblerParams::default());
        let mut touching = false;
        for i in 0..SECONDS * config.frame_rate as u64 {
            let (t, frame) = pad
                .poll(i as f64 / config.frame_rate)
                .expect("a frame is due every frame period");
            frames += 1;
            let contacts = extractor.process(frame, &image);
            blips += contacts.len();
            let tracked = tracker.update(contacts);
            reported += tracked.len();
            let now = !tracked.is_empty();
            touch_downs += usize::from(now && !touching);
            touching = now;
            symbols += usize::from(assembler.push(t, tracked, &config.geometry).is_some());
        }
    }
    let hours = frames as f64 / config.frame_rate / 3600.0;
    let model = NoiseModel {
        sigma: config.noise,
        cells: config.geometry.cells(),
        frame_rate: config.frame_rate,
    };
    let expected = model.blips_per_hour(image.threshold) * hours;
    println!(
        "{hours} h of noise-only frames (sigma {}, threshold {}): {blips} blips over the \
         threshold (model {expected:.2}, {:.2e} per cell and frame); after {}-frame \
         confirmation: {reported} contacts, {touch_downs} touch-downs, {symbols} symbols \
         (model {:.1e} per hour)",
        config.noise,
        image.threshold,
        model.cell_exceedance(image.threshold),
        tracker_params.confirm_frames,
        model.false_contacts_per_hour(image.threshold, &tracker_params),
    );
    // The noise does cross the threshold, about as often as the model says (5 sigma of a
    // Poisson count): the test exercises the blips, and the model's figures are the sensor's.
    assert!(blips > 0);
    assert!(
        (blips as f64 - expected).abs() <= 5.0 * expected.sqrt() + 1.0,
        "{blips} blips, model {expected}"
    );
    assert_eq!((reported, touch_downs, symbols), (0, 0, 0));
}

#[test]
fn real_touches_still_come_through_after_one_frame() {
    // A press held for 0.3 s at the pad's lightest gesture pressure and a 2 kPa touch (the
    // DSAMOD-6's lower limit): both are reported, from their second frame on.
    let g = Geometry::DSAMOD6;
    for pressure_kpa in [30.0, 2.0] {
        let v = Variation {
            pressure_kpa,
            ..Variation::default()
        };
        let item = path_item(&[(7.0, 5.0)], Some(0.3), &v, &g);
        let mut sensor = SimulatedDsamod6::new(SimConfig::default(), item.script, false);
        let mut pipeline = Pipeline::new(g, PipelineParams::default());
        let mut seen = Vec::new();
        for i in 0..20u32 {
            let t = f64::from(i) * 0.02;
            let reading = sensor.poll(t).unwrap().expect("a frame every 20 ms");
            seen.push(pipeline.track(&reading).len());
        }
        assert_eq!(seen[0], 0, "{pressure_kpa} kPa: {seen:?}");
        assert!(
            seen[1..15].iter().all(|n| *n == 1),
            "{pressure_kpa} kPa: {seen:?}"
        );
    }
}
