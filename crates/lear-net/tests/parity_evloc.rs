//! EVLoc parity against the official PyTorch model (fixtures/parity/README.md):
//! formula weights by name, `.pth` import, and every stored intermediate, free-running and
//! teacher-forced, within the README's recommended tolerances. Sizes and the iteration count
//! come from the fixture, the folder from `LEAR_PARITY_FIXTURE`.

mod common;

use burn::tensor::{Device, Tensor};
use common::{
    Fixture, check_formula_sums, check_teacher_forced, fixture_iter_state, fixture_path,
    tensors_by_official_key,
};
use lear_net::{
    BackboneEvent, EVLOC_KEYS, IterOutput, NetConfig, apply_formula, evloc_official_key,
    import_pytorch,
};

/// README "Recommended tolerances", evloc: (tensor, atol free, atol forced).
const TOLERANCES: &[(&str, f32, f32)] = &[
    ("f_d", 2e-4, 2e-4),
    ("f_ev", 3e-4, 3e-4),
    ("cnet_out", 2e-3, 2e-3),
    ("corr_iter1", 7e-4, 7e-4),
    ("up_mask_iter1", 5e-5, 5e-5),
    ("coords1_iter1", 2e-4, 2e-4),
    ("flow8_iter1", 2e-4, 2e-4),
    ("hidden_iter1", 4e-4, 4e-4),
    ("coords1_iter2", 3e-4, 3e-4),
    ("flow8_iter2", 2e-4, 2e-4),
    ("hidden_iter2", 5e-4, 4e-4),
    ("coords1_iter3", 4e-4, 3e-4),
    ("flow8_iter3", 4e-4, 2e-4),
    ("hidden_iter3", 8e-4, 4e-4),
    ("flow_up_iter1", 4e-4, 4e-4),
    ("flow_up_iter2", 7e-4, 4e-4),
    ("flow_up_iter3", 2e-3, 5e-4),
    ("flow8_final", 4e-4, 2e-4),
];

/// The README's tolerance for `tensor`, or for tensors it has no row for (more iterations in
/// another fixture of the same form) its rule of thumb: 1e-3 · max|x|.
fn atol(fx: &Fixture, tensor: &str, forced: bool) -> f32 {
    TOLERANCES
        .iter()
        .find(|(n, _, _)| *n == tensor)
        .map(|&(_, free, tf)| if forced { tf } else { free })
        .unwrap_or_else(|| 1e-3 * fx.max_abs(tensor))
}

fn formula_model(device: &Device) -> BackboneEvent {
    let model = BackboneEvent::new(&NetConfig::default(), device).expect("default config");
    apply_formula(model, &evloc_official_key)
        .expect("formula weights")
        .0
}

#[test]
fn formula_weights_match_the_key_list_sums() {
    let model = formula_model(&common::device());
    check_formula_sums(&model, &evloc_official_key, "state_dict_keys_evloc.txt");
}

#[test]
fn importing_the_formula_checkpoint_gives_the_formula_weights() {
    let device = common::device();
    let path = fixture_path("evloc_formula.pth");
    let fresh = BackboneEvent::new(&NetConfig::default(), &device).unwrap();
    let (imported, report) =
        import_pytorch(fresh, &path, &EVLOC_KEYS).unwrap_or_else(|e| panic!("{e}"));
    // Of the 211 entries, the 2 × 5 `downsample.1` aliases and the 15 other BatchNorm
    // `num_batches_tracked` counters stay unused.
    assert_eq!(report.ignored.len(), 10 + 15, "{:?}", report.ignored);
    assert_eq!(report.applied, 211 - 25);
    let a = tensors_by_official_key(&imported, &evloc_official_key);
    let b = tensors_by_official_key(&formula_model(&device), &evloc_official_key);
    assert_eq!(a.len(), b.len());
    for (key, (shape, values)) in &b {
        let (s, v) = a
            .get(key)
            .unwrap_or_else(|| panic!("imported model lacks `{key}`"));
        assert_eq!(s, shape, "`{key}` shape");
        assert!(
            v == values,
            "`{key}`: imported values differ from the formula"
        );
    }
}

#[test]
fn import_rejects_a_file_that_is_not_a_checkpoint() {
    let device = common::device();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bogus.pth");
    std::fs::write(&path, b"no zip here").unwrap();
    let model = BackboneEvent::new(&NetConfig::default(), &device).unwrap();
    let err = import_pytorch(model, &path, &EVLOC_KEYS)
        .unwrap_err()
        .to_string();
    assert!(err.contains("bogus.pth"), "{err}");
}

/// The iteration outputs the fixture stores, by name, for iteration `k` of `iters`.
fn iteration_tensors(k: usize, iters: usize, out: &IterOutput) -> Vec<(String, Tensor<4>)> {
    let mut named = vec![
        (format!("coords1_iter{k}"), out.state.coords1.clone()),
        (format!("flow8_iter{k}"), out.flow8.clone()),
        (format!("hidden_iter{k}"), out.state.net.clone()),
        (format!("flow_up_iter{k}"), out.flow_up.clone()),
    ];
    if k == iters {
        named.push(("flow8_final".to_string(), out.flow8.clone()));
    }
    named
}

#[test]
fn evloc_matches_the_official_intermediates() {
    let device = common::device();
    let fx = Fixture::load("evloc.safetensors");
    let (h, w, iters) = (
        fx.meta_usize("H"),
        fx.meta_usize("W"),
        fx.meta_usize("iters"),
    );
    let model = formula_model(&device);
    let depth: Tensor<4> = fx.tensor("input_depth", &device);
    let event: Tensor<4> = fx.tensor("input_event", &device);
    assert_eq!(depth.dims(), [1, 1, h, w]);

    fx.set_stage("encoder");
    let encoded = model.encode(depth.clone(), event.clone()).unwrap();
    fx.check("f_d", encoded.f_d.clone(), atol(&fx, "f_d", false));
    fx.check("f_ev", encoded.f_ev.clone(), atol(&fx, "f_ev", false));
    fx.check(
        "cnet_out",
        encoded.cnet_out.clone(),
        atol(&fx, "cnet_out", false),
    );
    let (rec, initial) = model.start(&encoded);

    // Free-running: all iterations on our own state.
    fx.set_stage("free");
    let mut state = initial.clone();
    for k in 1..=iters {
        let out = model.step(&rec, state);
        if k == 1 {
            fx.check(
                "corr_iter1",
                out.corr.clone(),
                atol(&fx, "corr_iter1", false),
            );
            fx.check(
                "up_mask_iter1",
                out.up_mask.clone(),
                atol(&fx, "up_mask_iter1", false),
            );
        }
        for (name, t) in iteration_tensors(k, iters, &out) {
            fx.check(&name, t, atol(&fx, &name, false));
        }
        state = out.state;
    }

    // Teacher-forced: iteration K restarts from the fixture's state after K − 1.
    check_teacher_forced(
        &fx,
        iters,
        |k| fixture_iter_state(&fx, k, &device),
        |state| model.step(&rec, state),
        |k, out| iteration_tensors(k, iters, out),
        |name| atol(&fx, name, true),
    );

    // The one-call inference API gives the same result as the step-by-step run.
    fx.set_stage("forward");
    let out = model.forward(depth, event, iters, true).unwrap();
    assert_eq!(out.flow_up_all.len(), iters);
    fx.check(
        &format!("flow_up_iter{iters}"),
        out.flow_up,
        atol(&fx, &format!("flow_up_iter{iters}"), false),
    );
    fx.check("flow8_final", out.flow8, atol(&fx, "flow8_final", false));
    fx.assert_all_within_tolerance();
}

/// The checks can fail: a tensor out of tolerance fails the test at the end of the comparisons.
#[test]
#[should_panic(expected = "1 tensor(s) out of tolerance")]
fn a_tensor_out_of_tolerance_fails_the_test() {
    let device = common::device();
    let fx = Fixture::load("evloc.safetensors");
    let depth: Tensor<4> = fx.tensor("input_depth", &device);
    fx.check("input_depth", depth.clone(), 0.0);
    fx.check("input_depth", depth + 1e-3, 1e-4);
    fx.assert_all_within_tolerance();
}

/// …and also when a test forgets to ask: the fixture reports its failures when dropped.
#[test]
#[should_panic(expected = "out of tolerance")]
fn an_unreported_failure_fails_the_test_on_drop() {
    let device = common::device();
    let fx = Fixture::load("evloc.safetensors");
    fx.check(
        "input_event",
        fx.tensor::<4>("input_event", &device) * 2.0,
        1e-4,
    );
}
