//! Tests of LEAR: parameter counts, config and input checks, shapes, stepping, IFR, the CFF-only
//! ablation, save and load.

use super::*;
use burn::tensor::Distribution;

#[test]
fn parameter_count_matches_the_reference() {
    // lear-reference.md §2.10: Backbone_Edge_FF 27,766,239; enhance_corr_layer 271,188;
    // edge_update_block 5,899,776; Decoder_Edge 1,483. burn's `num_params` also counts the
    // running mean and variance of cnet's 1,440 BatchNorm channels, which §2.10 excludes.
    let device = crate::test_device();
    let model = BackboneEdgeFF::new(&LearConfig::default(), &device).unwrap();
    let bn_running = 2 * 1_440;
    assert_eq!(model.num_params(), 27_766_239 + bn_running);
    assert_eq!(
        model.enhance_corr_layer.as_ref().map(|c| c.num_params()),
        Some(271_188)
    );
    assert_eq!(
        model.edge_update_block.as_ref().map(|b| b.num_params()),
        Some(5_899_776)
    );
    assert_eq!(model.edge_detector.num_params(), 1_483);
    // CFF only: no enhancement, no edge GRU.
    let cff = BackboneEdgeFF::new(&LearConfig::default().with_ifr(false), &device).unwrap();
    assert_eq!(
        cff.num_params(),
        27_766_239 + bn_running - 271_188 - 5_899_776
    );
}

#[test]
fn rejects_bad_configs_and_inputs() {
    let device = crate::test_device();
    let err = BackboneEdgeFF::new(
        &LearConfig::tiny().with_edge_widths([4, 6, 8, 9, 12]),
        &device,
    )
    .unwrap_err();
    assert!(err.to_string().contains("edge_widths[3]"), "{err}");
    let model = BackboneEdgeFF::new(&LearConfig::tiny(), &device).unwrap();
    let d = Tensor::<4>::zeros([1, 1, 24, 40], &device);
    let e = Tensor::<4>::zeros([1, 2, 24, 40], &device);
    assert!(
        model
            .forward(d, e, 1, false)
            .unwrap_err()
            .to_string()
            .contains("24×40")
    );
    let d = Tensor::<4>::zeros([1, 1, 32, 40], &device);
    let e = Tensor::<4>::zeros([1, 1, 32, 40], &device);
    assert!(
        model
            .forward(d, e, 1, false)
            .unwrap_err()
            .to_string()
            .contains("event")
    );
}

#[test]
fn forward_shapes_edges_and_iterations() {
    let device = crate::test_device();
    let model = BackboneEdgeFF::new(&LearConfig::tiny(), &device).unwrap();
    let d = Tensor::<4>::random([2, 1, 32, 48], Distribution::Uniform(0.0, 1.0), &device);
    let e = Tensor::<4>::random([2, 2, 32, 48], Distribution::Uniform(0.0, 1.0), &device);
    let all = model.forward(d.clone(), e.clone(), 3, true).unwrap();
    assert_eq!(all.flow_up.dims(), [2, 2, 32, 48]);
    assert_eq!(all.flow8.dims(), [2, 2, 4, 6]);
    assert_eq!(all.edge_prob.dims(), [2, 1, 32, 48]);
    assert_eq!((all.flow_up_all.len(), all.edge_prob_all.len()), (3, 3));
    // keep_all only changes what is returned, not the last outputs.
    let last = model.forward(d, e, 3, false).unwrap();
    assert!(last.flow_up_all.is_empty() && last.edge_prob_all.is_empty());
    assert_eq!(
        (last.flow_up - all.flow_up)
            .abs()
            .max()
            .into_scalar::<f32>(),
        0.0
    );
    assert_eq!(
        (last.edge_prob - all.edge_prob_all[2].clone())
            .abs()
            .max()
            .into_scalar::<f32>(),
        0.0
    );
}

#[test]
fn advance_reaches_the_state_step_reaches() {
    let device = crate::test_device();
    let data = |t: Tensor<4>| t.into_data().try_to_vec::<f32>().unwrap();
    for config in [LearConfig::tiny(), LearConfig::tiny().with_ifr(false)] {
        let model = BackboneEdgeFF::new(&config, &device).unwrap();
        let d = Tensor::<4>::random([1, 1, 32, 40], Distribution::Uniform(0.0, 1.0), &device);
        let e = Tensor::<4>::random([1, 2, 32, 40], Distribution::Uniform(0.0, 1.0), &device);
        let encoded = model.encode(d, e).unwrap();
        let (rec, state) = model.start(&encoded);
        // Two iterations each way, so that the second starts from a moved state.
        let stepped = model.step(&rec, model.step(&rec, state.clone(), true).state, false).state;
        let advanced = model.advance(&rec, model.advance(&rec, state));
        assert_eq!(data(stepped.flow.coords1), data(advanced.flow.coords1));
        assert_eq!(data(stepped.flow.net), data(advanced.flow.net));
        assert_eq!(data(stepped.edge_hidden), data(advanced.edge_hidden));
    }
}

#[test]
fn ifr_refreshes_only_the_hidden_half_of_e4() {
    let device = crate::test_device();
    let model = BackboneEdgeFF::new(&LearConfig::tiny(), &device).unwrap();
    let d = Tensor::<4>::random([1, 1, 32, 32], Distribution::Uniform(0.0, 1.0), &device);
    let e = Tensor::<4>::random([1, 2, 32, 32], Distribution::Uniform(0.0, 1.0), &device);
    let encoded = model.encode(d, e).unwrap();
    let (rec, state) = model.start(&encoded);
    let h0 = state.edge_hidden.clone();
    let out = model.step(&rec, state, true);
    assert!(out.warped_event.is_some() && out.edge_logit.is_some());
    assert!(
        (out.state.edge_hidden - h0)
            .abs()
            .max()
            .into_scalar::<f32>()
            > 0.0
    );
    let half = model.config.edge_hidden_dim();
    let c_init = encoded.edges.e4.slice([0..1, half..2 * half, 0..4, 0..4]);
    assert_eq!(
        (rec.edge_context.clone() - c_init)
            .abs()
            .max()
            .into_scalar::<f32>(),
        0.0
    );
}

#[test]
fn cff_only_decodes_once_before_the_loop() {
    let device = crate::test_device();
    let model = BackboneEdgeFF::new(&LearConfig::tiny().with_ifr(false), &device).unwrap();
    assert!(model.edge_update_block.is_none() && model.enhance_corr_layer.is_none());
    let d = Tensor::<4>::random([1, 1, 32, 32], Distribution::Uniform(0.0, 1.0), &device);
    let e = Tensor::<4>::random([1, 2, 32, 32], Distribution::Uniform(0.0, 1.0), &device);
    let out = model.forward(d, e, 2, true).unwrap();
    assert_eq!((out.flow_up_all.len(), out.edge_prob_all.len()), (2, 1));
}

#[test]
fn save_load_round_trip_keeps_weights_and_config() {
    let device = crate::test_device();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lear.bpk");
    let config = LearConfig::tiny();
    let model = BackboneEdgeFF::new(&config, &device).unwrap();
    save_lear(&model, &path).unwrap();
    let loaded = load_lear(&path, &device).unwrap();
    assert_eq!(loaded.config, config);
    let d = Tensor::<4>::random([1, 1, 32, 32], Distribution::Uniform(0.0, 1.0), &device);
    let e = Tensor::<4>::random([1, 2, 32, 32], Distribution::Uniform(0.0, 1.0), &device);
    let a = model.forward(d.clone(), e.clone(), 2, false).unwrap();
    let b = loaded.forward(d, e, 2, false).unwrap();
    assert_eq!(
        (a.flow_up - b.flow_up).abs().max().into_scalar::<f32>(),
        0.0
    );
    assert_eq!(
        (a.edge_prob - b.edge_prob).abs().max().into_scalar::<f32>(),
        0.0
    );
    // An EVLoc file is refused by name.
    let evloc = crate::evloc::BackboneEvent::new(&NetConfig::tiny(), &device).unwrap();
    let other = dir.path().join("evloc.bpk");
    crate::weights::save_evloc(&evloc, &other).unwrap();
    let err = load_lear(&other, &device).unwrap_err().to_string();
    assert!(
        err.contains("evloc.bpk") && err.contains("`evloc`"),
        "{err}"
    );
}

#[test]
fn lear_on_rgb_encodes_the_unmapped_three_channel_frame() {
    let device = crate::test_device();
    let mut config = LearConfig::tiny();
    config.net = config.net.with_image_input(crate::ImageInput::Rgb);
    let model = BackboneEdgeFF::new(&config, &device).unwrap();
    let events = BackboneEdgeFF::new(&LearConfig::tiny(), &device).unwrap();
    assert_eq!(model.num_params(), events.num_params() + 7 * 7 * config.net.encoder_widths[0]);
    let d = Tensor::<4>::random([1, 1, 32, 48], Distribution::Uniform(0.0, 1.0), &device);
    let image = Tensor::<4>::random([1, 3, 32, 48], Distribution::Uniform(-2.0, 2.5), &device);
    let out = model.forward(d.clone(), image, 2, false).unwrap();
    assert_eq!((out.flow_up.dims(), out.edge_prob.dims()), ([1, 2, 32, 48], [1, 1, 32, 48]));
    let err = model.forward(d, Tensor::zeros([1, 2, 32, 48], &device), 1, false).unwrap_err().to_string();
    assert!(err.contains("RGB frame"), "{err}");
}
