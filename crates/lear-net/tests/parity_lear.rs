//! LEAR parity against the official PyTorch `Backbone_Edge_FF` (fixtures/parity/README.md):
//! formula weights by name, and every stored intermediate (encoders, edge features, context,
//! first lookup and enhancement, first warp, per-iteration states teacher-forced from the
//! fixture's previous state, flows, edge logits and probabilities) within the fixture folder's
//! `tolerances.csv`. Sizes and the iteration count come from the fixture, the folder (and with it
//! the tolerances) from `LEAR_PARITY_FIXTURE`.
//!
//! The README shows LEAR's recurrence amplifying float32 differences ~10× per iteration with
//! formula weights, so iterations are checked teacher-forced; free-running values (iteration 2
//! on, `flow8_final`, the last `flow_up`) are checked only where the csv gives a free tolerance
//! that is a number: not where it says `chaotic` or `none`, nor for a tensor without a row.

mod common;

use burn::tensor::{Device, Tensor};
use common::{
    Fixture, Tol, Tolerances, check_formula_sums, check_teacher_forced, fixture_dir,
    fixture_iter_state, shipped_fixture_dir, tensors_by_official_key,
};
use lear_net::{
    BackboneEdgeFF, LearConfig, LearIterOutput, LearState, apply_formula, evloc_official_key,
    import_lear,
};

/// The fixture's `tolerances.csv` row for `tensor`: (free, forced).
fn row(tols: &Tolerances, tensor: &str) -> Option<(Tol, Tol)> {
    tols.get("lear", tensor)
}

/// Teacher-forced (and first-iteration) tolerance: the csv's, or for a tensor it has no row for
/// (another fixture with more iterations) the rule of thumb for forced LEAR iterations,
/// 1e-2 · max|x|.
fn atol_forced(fx: &Fixture, tols: &Tolerances, tensor: &str) -> Tol {
    row(tols, tensor)
        .map(|(_, forced)| forced)
        .unwrap_or_else(|| Tol::Atol(1e-2 * fx.max_abs(tensor)))
}

/// Encoder (and other compared-once) tolerance: the csv's free column, or for a tensor it has no
/// row for the rule of thumb 1e-3 · max|x|.
fn atol_encoder(fx: &Fixture, tols: &Tolerances, tensor: &str) -> Tol {
    row(tols, tensor)
        .map(|(free, _)| free)
        .unwrap_or_else(|| Tol::Atol(1e-3 * fx.max_abs(tensor)))
}

/// Free-running tolerance (iteration 2 on): the csv's free column, which [`Fixture::check_tol`]
/// does not compare where it is `chaotic` or `none`; a tensor without a row is not compared
/// free-running at all (`None`).
fn atol_free(tols: &Tolerances, tensor: &str) -> Option<Tol> {
    row(tols, tensor).map(|(free, _)| free)
}

/// Compares `tensor` free-running where the csv gives it a free tolerance (see [`atol_free`]).
#[track_caller]
fn check_free(fx: &Fixture, tols: &Tolerances, tensor: &str, actual: Tensor<4>) {
    match atol_free(tols, tensor) {
        Some(tol) => {
            fx.check_tol(tensor, actual, tol);
        }
        None => fx.skip(tensor, "no row in tolerances.csv"),
    }
}

fn formula_model(device: &Device) -> BackboneEdgeFF {
    let model = BackboneEdgeFF::new(&LearConfig::default(), device).expect("default config");
    // LEAR's own keys (edge_layer*, fusion*, edge_detector.*, edge_update_block.*,
    // enhance_corr_layer) equal our paths; the shared RAFT parts remap as in EVLoc.
    apply_formula(model, &evloc_official_key)
        .expect("formula weights")
        .0
}

#[test]
fn formula_weights_match_the_key_list_sums() {
    let model = formula_model(&common::device());
    check_formula_sums(&model, &evloc_official_key, "state_dict_keys_lear.txt");
}

/// The iteration outputs the fixture stores, by name, for iteration `k` (the edge maps from
/// the logit, which the fixture stores as well: the probabilities are saturated).
fn iteration_tensors(k: usize, out: &LearIterOutput) -> Vec<(String, Tensor<4>)> {
    let logit = out.edge_logit.clone().expect("IFR decodes when asked");
    vec![
        (format!("coords1_iter{k}"), out.state.flow.coords1.clone()),
        (format!("flow8_iter{k}"), out.flow8.clone()),
        (format!("hidden_iter{k}"), out.state.flow.net.clone()),
        (format!("flow_up_iter{k}"), out.flow_up.clone()),
        (
            format!("edge_hidden_iter{k}"),
            out.state.edge_hidden.clone(),
        ),
        (format!("edge_logit_iter{k}"), logit.clone()),
        (
            format!("edge_prob_iter{k}"),
            burn::tensor::activation::sigmoid(logit),
        ),
    ]
}

#[test]
fn lear_matches_the_official_intermediates() {
    let device = common::device();
    let fx = Fixture::load("lear.safetensors");
    let tols = Tolerances::read(fixture_dir());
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
    for (name, t) in [
        ("f_d", encoded.f_d.clone()),
        ("f_ev", encoded.f_ev.clone()),
        ("cnet_out", encoded.cnet_out.clone()),
        ("edge_feat4_init", encoded.edges.e4.clone()),
        ("edge_feat5", encoded.edges.e5.clone()),
    ] {
        fx.check_tol(name, t, atol_encoder(&fx, &tols, name));
    }
    // The initial edge list's shapes [x_edge, e1..e5], stored as a 6×4 float tensor.
    let e = &encoded.edges;
    let shapes: Vec<f32> = [
        [1, 1, h, w],
        e.e1.dims(),
        e.e2.dims(),
        e.e3.dims(),
        e.e4.dims(),
        e.e5.dims(),
    ]
    .iter()
    .flat_map(|s| s.iter().map(|&d| d as f32))
    .collect();
    assert_eq!(
        shapes.as_slice(),
        fx.raw("edge_list_shapes").1,
        "edge list shapes"
    );

    let (rec, initial) = model.start(&encoded);

    // Iteration 1 (forced = free) and the free-running recurrence.
    fx.set_stage("free");
    let mut state = initial;
    for k in 1..=iters {
        let out = model.step(&rec, state, true);
        if k == 1 {
            fx.check_tol(
                "corr_iter1",
                out.corr.clone(),
                atol_forced(&fx, &tols, "corr_iter1"),
            );
            fx.check_tol(
                "corr_enhanced_iter1",
                out.corr_enhanced.clone(),
                atol_encoder(&fx, &tols, "corr_enhanced_iter1"),
            );
            let warped = out.warped_event.clone().expect("IFR warps");
            fx.check_tol(
                "warped_event_iter1",
                warped,
                atol_encoder(&fx, &tols, "warped_event_iter1"),
            );
        }
        for (name, t) in iteration_tensors(k, &out) {
            if k == 1 {
                fx.check_tol(&name, t, atol_forced(&fx, &tols, &name));
            } else {
                check_free(&fx, &tols, &name, t);
            }
        }
        if k == iters {
            check_free(&fx, &tols, "flow8_final", out.flow8.clone());
        }
        state = out.state;
    }

    // Teacher-forced: iteration K restarts from the fixture's state after K − 1 (coords1, net,
    // h_ED); our own F_D, F_EV, pyramid, inp, e1..e5 and c_ED.
    check_teacher_forced(
        &fx,
        iters,
        |k| LearState {
            flow: fixture_iter_state(&fx, k, &device),
            edge_hidden: fx.tensor(&format!("edge_hidden_iter{k}"), &device),
        },
        |state| model.step(&rec, state, true),
        |k, out| {
            let mut named = iteration_tensors(k, out);
            if k == iters {
                named.push(("flow8_final".to_string(), out.flow8.clone()));
            }
            named
        },
        |name| atol_forced(&fx, &tols, name),
    );

    // The one-call inference API returns what the step-by-step run gives: the official
    // test_mode triple (all flows, the last flow, all edge maps).
    fx.set_stage("forward");
    let out = model.forward(depth, event, iters, true).unwrap();
    assert_eq!(
        (out.flow_up_all.len(), out.edge_prob_all.len()),
        (iters, iters)
    );
    fx.check_tol(
        "flow_up_iter1",
        out.flow_up_all[0].clone(),
        atol_forced(&fx, &tols, "flow_up_iter1"),
    );
    fx.check_tol(
        "edge_prob_iter1",
        out.edge_prob_all[0].clone(),
        atol_forced(&fx, &tols, "edge_prob_iter1"),
    );
    let last = format!("flow_up_iter{iters}");
    check_free(&fx, &tols, &last, out.flow_up);
    fx.assert_all_within_tolerance();
}

/// End-to-end import of a LEAR checkpoint written by the official code with the formula
/// weights (there is no LEAR `.pth` in the fixture folder). Write one with the official
/// `Backbone_Edge_FF`, load the formula values (README) into it, save
/// `torch.save(torch.nn.DataParallel(model).state_dict(), path)`, and run
/// `LEAR_FORMULA_PTH=path cargo test -p lear-net --test parity_lear -- --ignored`.
#[test]
#[ignore = "needs a LEAR formula checkpoint written by the official code: set LEAR_FORMULA_PTH"]
fn importing_a_lear_formula_checkpoint_gives_the_formula_weights() {
    let path = std::env::var_os("LEAR_FORMULA_PTH")
        .map(std::path::PathBuf::from)
        .expect("set LEAR_FORMULA_PTH to a LEAR formula-weights .pth (see this test's doc)");
    let device = common::device();
    let (imported, report) = import_lear(&path, &device).unwrap_or_else(|e| panic!("{e}"));
    // Of the 275 entries, the 2 × 5 `downsample.1` aliases and the 15 other BatchNorm
    // `num_batches_tracked` counters stay unused.
    assert_eq!(report.ignored.len(), 10 + 15, "{:?}", report.ignored);
    assert_eq!(report.applied, 275 - 25);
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

/// Every lear row of the fixture's `tolerances.csv` names a tensor of `lear.safetensors` (a
/// misspelt name would leave the tensor unchecked free-running, or to the rule of thumb).
#[test]
fn every_lear_tolerance_row_names_a_fixture_tensor() {
    let tols = Tolerances::read(fixture_dir());
    let fx = Fixture::load("lear.safetensors");
    let unknown: Vec<&str> = tols
        .tensors("lear")
        .into_iter()
        .filter(|t| !fx.has(t))
        .collect();
    assert!(
        unknown.is_empty(),
        "{}: lear rows for tensors lear.safetensors lacks: {unknown:?}",
        tols.path.display()
    );
}

/// The tolerances this test had hard-coded before it read `tolerances.csv`: (tensor, free,
/// forced); `None` free = "chaotic", `None` forced = no teacher-forced check.
const HARD_CODED_BEFORE_CSV: &[(&str, Option<f32>, Option<f32>)] = &[
    ("f_d", Some(2e-2), None),
    ("f_ev", Some(3e-4), None),
    ("cnet_out", Some(2e-3), None),
    ("corr_iter1", Some(6e-2), Some(6e-2)),
    ("corr_enhanced_iter1", Some(4e-2), None),
    ("coords1_iter1", Some(2e-3), Some(2e-3)),
    ("flow8_iter1", Some(2e-3), Some(2e-3)),
    ("hidden_iter1", Some(2e-2), Some(2e-2)),
    ("coords1_iter2", Some(2e-2), Some(9e-4)),
    ("flow8_iter2", Some(2e-2), Some(9e-4)),
    ("hidden_iter2", Some(1e-1), Some(8e-3)),
    ("coords1_iter3", Some(2e-1), Some(9e-4)),
    ("flow8_iter3", Some(2e-1), Some(9e-4)),
    ("hidden_iter3", None, Some(8e-3)),
    ("flow_up_iter1", Some(5e-3), Some(5e-3)),
    ("flow_up_iter2", Some(6e-2), Some(4e-3)),
    ("flow_up_iter3", Some(7e-1), Some(3e-3)),
    ("flow8_final", Some(2e-1), Some(9e-4)),
    ("edge_feat4_init", Some(9e-3), None),
    ("edge_feat5", Some(9e-3), None),
    ("warped_event_iter1", Some(8e-3), None),
    ("edge_hidden_iter1", Some(2.0), Some(2.0)),
    ("edge_hidden_iter2", Some(3.0), Some(4e-1)),
    ("edge_hidden_iter3", Some(8.0), Some(2e-1)),
    ("edge_logit_iter1", Some(6e-2), Some(6e-2)),
    ("edge_logit_iter2", Some(2e-1), Some(2e-2)),
    ("edge_logit_iter3", Some(4e-1), Some(2e-2)),
    ("edge_prob_iter1", Some(2e-3), Some(2e-3)),
    ("edge_prob_iter2", Some(5e-3), Some(4e-4)),
    ("edge_prob_iter3", Some(3e-2), Some(9e-4)),
];

/// The shipped `tolerances.csv` (fixtures/parity, whatever `LEAR_PARITY_FIXTURE` says) has a row
/// for every tensor of the old hard-coded table, none of them looser: a number at most the old
/// one wherever the old table had a number, `chaotic` where it had no free tolerance, `none`
/// where it had no forced one.
#[test]
fn the_shipped_tolerances_csv_keeps_the_hard_coded_lear_tolerances() {
    let tols = Tolerances::read(shipped_fixture_dir());
    let not_looser = |csv: Tol, old: Option<f32>, otherwise: Tol| match old {
        Some(old) => matches!(csv, Tol::Atol(a) if a <= old),
        None => csv == otherwise,
    };
    for &(tensor, free, forced) in HARD_CODED_BEFORE_CSV {
        let (csv_free, csv_forced) = tols
            .get("lear", tensor)
            .unwrap_or_else(|| panic!("{}: no lear row for `{tensor}`", tols.path.display()));
        assert!(
            not_looser(csv_free, free, Tol::Chaotic),
            "lear `{tensor}` free: csv {csv_free:?}, hard-coded {free:?}"
        );
        assert!(
            not_looser(csv_forced, forced, Tol::None),
            "lear `{tensor}` forced: csv {csv_forced:?}, hard-coded {forced:?}"
        );
    }
}
