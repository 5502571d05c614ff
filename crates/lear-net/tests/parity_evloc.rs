//! EVLoc parity against the official PyTorch model (fixtures/parity/README.md):
//! formula weights by name, `.pth` import, and every stored intermediate, free-running and
//! teacher-forced, within the fixture folder's `tolerances.csv` (`chaotic` or `none`: that
//! comparison is not made; a tensor without a row: 1e-3 · max|x|). Sizes and the iteration
//! count come from the fixture, the folder (and with it the tolerances) from
//! `LEAR_PARITY_FIXTURE`. Also the tests of the `tolerances.csv` parser (`common::Tolerances`).

mod common;

use burn::tensor::{Device, Tensor};
use common::{
    Fixture, Tol, Tolerances, check_formula_sums, check_teacher_forced, fixture_dir,
    fixture_iter_state, fixture_path, shipped_fixture_dir, tensors_by_official_key,
};
use lear_net::{
    BackboneEvent, EVLOC_KEYS, IterOutput, NetConfig, apply_formula, evloc_official_key,
    import_pytorch,
};

/// The tolerance of `tensor` in the fixture's `tolerances.csv` (the free-running or the
/// teacher-forced column), or for a tensor it has no row for (more iterations in another fixture
/// of the same form) the rule of thumb 1e-3 · max|x|.
fn atol(fx: &Fixture, tols: &Tolerances, tensor: &str, forced: bool) -> Tol {
    match tols.get("evloc", tensor) {
        Some((free, tf)) => {
            if forced {
                tf
            } else {
                free
            }
        }
        None => Tol::Atol(1e-3 * fx.max_abs(tensor)),
    }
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
    let tols = Tolerances::read(fixture_dir());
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
    ] {
        fx.check_tol(name, t, atol(&fx, &tols, name, false));
    }
    let (rec, initial) = model.start(&encoded);

    // Free-running: all iterations on our own state.
    fx.set_stage("free");
    let mut state = initial.clone();
    for k in 1..=iters {
        let out = model.step(&rec, state);
        if k == 1 {
            fx.check_tol(
                "corr_iter1",
                out.corr.clone(),
                atol(&fx, &tols, "corr_iter1", false),
            );
            fx.check_tol(
                "up_mask_iter1",
                out.up_mask.clone(),
                atol(&fx, &tols, "up_mask_iter1", false),
            );
        }
        for (name, t) in iteration_tensors(k, iters, &out) {
            fx.check_tol(&name, t, atol(&fx, &tols, &name, false));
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
        |name| atol(&fx, &tols, name, true),
    );

    // The one-call inference API gives the same result as the step-by-step run.
    fx.set_stage("forward");
    let out = model.forward(depth, event, iters, true).unwrap();
    assert_eq!(out.flow_up_all.len(), iters);
    let last = format!("flow_up_iter{iters}");
    fx.check_tol(&last, out.flow_up, atol(&fx, &tols, &last, false));
    fx.check_tol(
        "flow8_final",
        out.flow8,
        atol(&fx, &tols, "flow8_final", false),
    );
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

/// Every evloc row of the fixture's `tolerances.csv` names a tensor of `evloc.safetensors` (a
/// misspelt name would leave the tensor to the rule of thumb).
#[test]
fn every_evloc_tolerance_row_names_a_fixture_tensor() {
    let tols = Tolerances::read(fixture_dir());
    let fx = Fixture::load("evloc.safetensors");
    let unknown: Vec<&str> = tols
        .tensors("evloc")
        .into_iter()
        .filter(|t| !fx.has(t))
        .collect();
    assert!(
        unknown.is_empty(),
        "{}: evloc rows for tensors evloc.safetensors lacks: {unknown:?}",
        tols.path.display()
    );
}

/// The tolerances this test had hard-coded before it read `tolerances.csv`: (tensor, free,
/// forced).
const HARD_CODED_BEFORE_CSV: &[(&str, f32, f32)] = &[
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

/// The shipped `tolerances.csv` (fixtures/parity, whatever `LEAR_PARITY_FIXTURE` says) has a row
/// for every tensor of the old hard-coded table, none of them looser: every free tolerance a
/// number at most the old one, every forced one too, except for the tensors the old table gave
/// a forced value it never used (the encoders and `up_mask_iter1` are compared once, in the
/// free-running pass), which the csv marks `none`.
#[test]
fn the_shipped_tolerances_csv_keeps_the_hard_coded_evloc_tolerances() {
    const NOT_TEACHER_FORCED: &[&str] = &["f_d", "f_ev", "cnet_out", "up_mask_iter1"];
    let tols = Tolerances::read(shipped_fixture_dir());
    for &(tensor, free, forced) in HARD_CODED_BEFORE_CSV {
        let (csv_free, csv_forced) = tols
            .get("evloc", tensor)
            .unwrap_or_else(|| panic!("{}: no evloc row for `{tensor}`", tols.path.display()));
        assert!(
            matches!(csv_free, Tol::Atol(a) if a <= free),
            "evloc `{tensor}` free: csv {csv_free:?}, hard-coded {free:e}"
        );
        if NOT_TEACHER_FORCED.contains(&tensor) {
            assert_eq!(csv_forced, Tol::None, "evloc `{tensor}` forced");
        } else {
            assert!(
                matches!(csv_forced, Tol::Atol(a) if a <= forced),
                "evloc `{tensor}` forced: csv {csv_forced:?}, hard-coded {forced:e}"
            );
        }
    }
}

/// The message of the panic `f` raises.
fn panic_message<R>(f: impl FnOnce() -> R + std::panic::UnwindSafe) -> String {
    let payload = match std::panic::catch_unwind(f) {
        Ok(_) => panic!("expected a panic"),
        Err(payload) => payload,
    };
    payload
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_default()
}

fn parse_csv(text: &str) -> Tolerances {
    Tolerances::parse(text, std::path::Path::new("fx/tolerances.csv"))
}

#[test]
fn tolerances_csv_tells_numbers_chaotic_and_none_apart() {
    let tols = parse_csv(
        "# max |ours - fixture| <= atol\r\n\
         arch,tensor,atol_free,atol_forced\r\n\
         \r\n\
         evloc,f_d,2e-04,none\r\n\
         # a comment between rows\r\n\
         lear,hidden_iter3,chaotic,8e-03\r\n\
         lear,edge_hidden_iter1,2e+00,0.5\r\n\
         lear,f_d,0,none",
    );
    assert_eq!(tols.get("evloc", "f_d"), Some((Tol::Atol(2e-4), Tol::None)));
    assert_eq!(
        tols.get("lear", "hidden_iter3"),
        Some((Tol::Chaotic, Tol::Atol(8e-3)))
    );
    assert_eq!(
        tols.get("lear", "edge_hidden_iter1"),
        Some((Tol::Atol(2.0), Tol::Atol(0.5)))
    );
    assert_eq!(tols.get("lear", "f_d"), Some((Tol::Atol(0.0), Tol::None)));
    assert_eq!(tols.get("evloc", "hidden_iter3"), None, "rows are per arch");
    assert_eq!(tols.get("lear", "flow8_final"), None);
    assert_eq!(
        tols.tensors("lear"),
        ["edge_hidden_iter1", "f_d", "hidden_iter3"]
    );
    assert_eq!(Tol::Atol(2e-4).atol(), Some(2e-4));
    assert_eq!(Tol::Chaotic.atol(), None);
}

#[test]
fn tolerances_csv_errors_name_the_file_line_and_field() {
    let header = "# comment\narch,tensor,atol_free,atol_forced\n";
    for (rows, expected) in [
        (
            "evloc,f_d,2e-04,none\nevloc,f_ev,3e-0x4,none\n",
            "fx/tolerances.csv:4: field atol_free: `3e-0x4` is not a float",
        ),
        (
            "evloc,f_d,2e-04,chaotc\n",
            "fx/tolerances.csv:3: field atol_forced: `chaotc` is not a float",
        ),
        (
            "evloc,f_d,-1e-4,none\n",
            "fx/tolerances.csv:3: field atol_free: `-1e-4` is not a non-negative finite",
        ),
        (
            "evloc,f_d,NaN,none\n",
            "fx/tolerances.csv:3: field atol_free: `NaN` is not a non-negative finite",
        ),
        (
            "evloc,f_d,2e-04\n",
            "fx/tolerances.csv:3: expected 4 comma-separated fields",
        ),
        (
            "evlco,f_d,2e-04,none\n",
            "fx/tolerances.csv:3: field arch: `evlco`",
        ),
        (
            "evloc,,2e-04,none\n",
            "fx/tolerances.csv:3: field tensor is empty",
        ),
        (
            "evloc,f_d,2e-04,none\n\nevloc,f_d,1e-04,none\n",
            "fx/tolerances.csv:5: a second row for evloc `f_d` (the first is line 3)",
        ),
    ] {
        let text = format!("{header}{rows}");
        let msg = panic_message(|| parse_csv(&text));
        assert!(
            msg.contains(expected),
            "{text:?}: got {msg:?}, expected {expected:?}"
        );
    }
    let msg = panic_message(|| parse_csv("evloc,f_d,2e-04,none\n"));
    assert!(
        msg.contains(
            "fx/tolerances.csv:1: expected the header `arch,tensor,atol_free,atol_forced`"
        ),
        "{msg}"
    );
    let msg = panic_message(|| parse_csv("# only a comment\n"));
    assert!(msg.contains("fx/tolerances.csv: no header line"), "{msg}");
}

#[test]
fn a_fixture_folder_without_tolerances_csv_fails_naming_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let msg = panic_message(|| Tolerances::read(dir.path()));
    let path = dir.path().join("tolerances.csv");
    assert!(msg.contains(&path.display().to_string()), "{msg}");
    assert!(
        msg.contains("every parity fixture folder needs a tolerances.csv"),
        "{msg}"
    );
}
