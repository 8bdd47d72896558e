//! The bad-scene corpus of `tests/bad_input/`, one `#[test]` per file.
//!
//! The corpus is self-describing. Each `tests/bad_input/*.toml` opens with
//!
//! ```text
//! # expect: KEY -- what is wrong
//! # args: --set mesh.p=-3          (optional: extra arguments to `vesica run`)
//! # names-file: no (why)           (optional: the fault is not in the file)
//! # must-say: TEXT                 (optional, repeatable: words a clear message has)
//! ```
//!
//! KEY must appear in the message (after the scene's own path is taken out of it),
//! either literally (`material.types[1].fraction`) or as its parent path and its last
//! segment, both in backticks (`` `mesh`: missing field `q` `` names `mesh.q`).
//! For TOML syntax errors KEY is the position, e.g. `line 5`.
//!
//! Every corpus file is one `#[test]` (listed in `corpus!` below; a test checks that
//! the list and the directory agree), so a failing case shows up by name.
//! `cargo test --release --test cli bad_input:: -- --nocapture` also prints what vesica
//! said for every case.

use std::path::{Path, PathBuf};

use super::*;

/// The header of a corpus file.
#[derive(Debug)]
pub(super) struct Case {
    pub(super) path: PathBuf,
    pub(super) key: String,
    why: String,
    args: Vec<String>,
    names_file: bool,
    must_say: Vec<String>,
}

pub(super) fn parse_case(path: &Path) -> Case {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: cannot read corpus file: {e}", path.display()));
    let mut lines = text.lines();
    let first = lines.next().unwrap_or("");
    let rest = first.strip_prefix("# expect: ").unwrap_or_else(|| {
        panic!(
            "{}: the first line must be `# expect: KEY -- what is wrong`, not {first:?}",
            path.display()
        )
    });
    let (key, why) = rest.split_once(" -- ").unwrap_or_else(|| {
        panic!(
            "{}: `# expect: KEY -- what is wrong`: no ` -- `",
            path.display()
        )
    });
    let mut case = Case {
        path: path.to_path_buf(),
        key: key.trim().to_string(),
        why: why.trim().to_string(),
        args: Vec::new(),
        names_file: true,
        must_say: Vec::new(),
    };
    assert!(
        !case.key.is_empty(),
        "{}: empty expected key",
        path.display()
    );
    for line in lines.take_while(|l| l.starts_with('#')) {
        if let Some(a) = line.strip_prefix("# args:") {
            case.args.extend(a.split_whitespace().map(String::from));
        } else if let Some(v) = line.strip_prefix("# names-file:") {
            case.names_file = !v.trim().starts_with("no");
        } else if let Some(v) = line.strip_prefix("# must-say:") {
            case.must_say.push(v.trim().to_string());
        }
    }
    case
}

/// Runs one corpus file with `-o` into an empty temporary directory (also the working
/// directory, so a default-named output would land there too) and checks the contract.
fn check_corpus_file(file_name: &str) {
    let case = parse_case(&corpus_dir().join(file_name));
    let work = tempfile::tempdir().unwrap();
    let out = work.path().join("out.h5");
    let mut args = run_args(&case.path, &out);
    args.extend(case.args.iter().cloned());
    let o = run_in(work.path(), &args);
    eprintln!("{file_name}: {}", o.stderr.trim_end());
    let mut bad = contract_violations(
        &o,
        case.names_file.then_some(case.path.as_path()),
        Some(&case.key),
    );
    for w in &case.must_say {
        if !o.stderr.contains(w.as_str()) {
            bad.push(format!(
                "stderr does not say {w:?} (the reason / allowed values)"
            ));
        }
    }
    if out.exists() {
        bad.push("the output file was created".into());
    }
    only_files(work.path(), &[], &mut bad);
    assert!(
        bad.is_empty(),
        "{}",
        report(
            &format!(
                "tests/bad_input/{file_name}: {} (must name `{}`)\n  command: vesica {}",
                case.why,
                case.key,
                args[1..].join(" ")
            ),
            &o,
            &bad
        )
    );
}

macro_rules! corpus {
    ($($name:ident),* $(,)?) => {
        const CORPUS: &[&str] = &[$(stringify!($name)),*];
        $(
            #[test]
            fn $name() {
                check_corpus_file(concat!(stringify!($name), ".toml"));
            }
        )*
    };
}

corpus! {
    // Unknown and missing keys, at every level.
    key_unknown_root,
    key_unknown_table,
    key_unknown_mesh,
    key_unknown_material,
    key_unknown_material_types,
    key_unknown_energy,
    key_unknown_sampler,
    key_unknown_schedule,
    key_unknown_output,
    key_missing_mesh,
    key_missing_q,
    key_missing_type_fraction,
    key_empty_scene,
    key_missing_material,
    key_method_only,
    // Wrong value types.
    type_string_for_number,
    type_float_for_integer,
    type_negative_u32,
    type_negative_replicas,
    type_string_seed,
    type_string_for_bool,
    type_number_for_table,
    type_integer_for_string,
    type_long_string_for_number,
    // [mesh]
    mesh_p_q_zero,
    mesh_p_plus_q_too_large,
    mesh_p_too_large_for_u32,
    mesh_p_plus_q_overflow,
    mesh_q_u32_max,
    mesh_array_form,
    // [material], one type
    mat_eps_negative,
    mat_eps_zero,
    mat_eps_nan,
    mat_eps_missing,
    mat_kappa_negative,
    mat_kappa_inf,
    mat_kappa_and_fvk,
    mat_neither_kappa_nor_fvk,
    mat_fvk_zero,
    mat_fvk_negative,
    mat_line_tension_one_type,
    mat_line_tension_negative,
    mat_eps_huge_negative,
    // [[material.types]]
    types_fraction_above_one,
    types_fraction_negative,
    types_fraction_nan,
    types_fractions_sum_low,
    types_fractions_sum_high,
    types_duplicate_name,
    types_nine,
    types_empty_list,
    types_with_material_eps,
    types_with_material_kappa,
    types_with_material_fvk,
    types_eps_zero,
    types_kappa_negative,
    types_name_empty,
    types_name_comma,
    types_name_nul,
    types_name_control,
    types_one_with_line_tension,
    // [energy]
    energy_theta_zero,
    energy_theta_negative,
    energy_theta_above_180,
    energy_theta_nan,
    energy_bend_unknown,
    energy_pressure_nan,
    energy_pressure_inf,
    energy_pressure_minus_inf,
    energy_theta_nan_seung_nelson,
    // [sampler]
    sampler_sweeps_zero,
    sampler_step_zero,
    sampler_step_above_one,
    sampler_step_negative,
    sampler_kind_unknown,
    sampler_burnin_above_sweeps,
    sampler_quench_tolerance_zero,
    sampler_quench_tolerance_negative,
    sampler_quench_max_iterations_zero,
    sampler_t_max_inf_anneal,
    sampler_ladder_nan_anneal,
    sampler_replicas_i64_max,
    sampler_replicas_above_bound,
    // [sampler.schedule]
    sched_t_start_negative,
    sched_t_end_negative,
    sched_t_start_inf,
    sched_exponential_t_end_zero,
    sched_exponential_default_t_end,
    sched_exponential_t_start_zero,
    sched_power_exponent_zero,
    sched_kind_unknown,
    sched_kind_missing,
    sched_exponential_ratio_overflow,
    // Tempering.
    temper_t_min_negative,
    temper_t_min_zero,
    temper_t_max_negative,
    temper_t_max_inf,
    temper_t_min_above_t_max,
    temper_replicas_zero,
    temper_exchange_every_zero,
    temper_ladder_wrong_length,
    temper_ladder_not_increasing,
    temper_ladder_repeated,
    temper_ladder_zero_entry,
    temper_ladder_negative_entry,
    temper_ladder_unknown_name,
    temper_ladder_wrong_type,
    temper_adaptive_short_burnin,
    temper_burnin_above_sweeps,
    temper_scaled_ladder_overflow,
    temper_schedule_t_start_zero,
    // Population annealing, HMC, parameter ladders.
    pop_ess_fraction_zero,
    pop_every_zero,
    pop_resampling_unknown,
    pop_table_with_tempering,
    hmc_steps_zero,
    hmc_dt_nan,
    hmc_target_acceptance_one,
    step_adapt_with_tempering,
    step_adapt_target_one,
    step_adapt_every_zero,
    hmc_every_missing,
    hmc_adapt_without_burnin,
    // The quench.
    quench_method_unknown,
    quench_energy_tolerance_one,
    quench_smoothing_seung_nelson,
    quench_smoothing_not_decreasing,
    quench_stage_evaluations_with_fire,
    plad_first_value_not_scene,
    plad_theta_needs_critical,
    plad_line_tension_one_type,
    plad_values_repeated,
    plad_one_value,
    plad_replicas_mismatch,
    plad_key_unknown,
    plad_with_anneal,
    // [initial] and scene composition (base = PATH).
    initial_from_empty,
    base_missing,
    base_cycle,
    base_not_toml,
    base_not_a_string,
    base_merged_invalid,
    // [output]
    output_sample_every_zero,
    output_frame_every_zero,
    output_checkpoint_every_zero,
    output_checkpoint_seconds_zero,
    output_checkpoint_seconds_negative,
    output_checkpoint_seconds_nan,
    output_checkpoint_dir_missing,
    output_checkpoint_empty,
    output_checkpoint_dot,
    // TOML syntax.
    syntax_double_equals,
    syntax_unclosed_table,
    syntax_duplicate_key,
    syntax_unterminated_string,
    syntax_nul_byte,
    // The command line: --set, --seed, --threads.
    cli_set_negative_p,
    cli_set_index_out_of_range,
    cli_set_list_by_name,
    cli_set_nonsense,
    cli_set_unknown_key,
    cli_set_into_value,
    cli_set_empty_segment,
    cli_set_string_for_number,
    cli_set_out_of_range,
    cli_set_second_of_two_bad,
    cli_seed_override_negative,
    cli_seed_above_u64,
    cli_threads_zero,
    cli_threads_not_a_number,
}

#[test]
fn every_corpus_file_is_listed_and_self_describing() {
    let files: Vec<String> = entries(&corpus_dir());
    let mut listed: Vec<String> = CORPUS.iter().map(|n| format!("{n}.toml")).collect();
    listed.sort();
    let unlisted: Vec<&String> = files.iter().filter(|f| !listed.contains(f)).collect();
    let missing: Vec<&String> = listed.iter().filter(|f| !files.contains(f)).collect();
    assert!(
        unlisted.is_empty() && missing.is_empty(),
        "tests/bad_input/ and corpus! disagree: not listed {unlisted:?}, no such file {missing:?}"
    );
    assert!(
        files.len() >= 30,
        "the corpus has only {} files",
        files.len()
    );
    for f in &files {
        let case = parse_case(&corpus_dir().join(f));
        assert!(!case.why.is_empty(), "{f}: say what is wrong");
        let size = std::fs::metadata(&case.path).unwrap().len();
        assert!(size < 2000, "{f}: corpus files are small ({size} bytes)");
    }
}

#[test]
fn the_key_check_itself() {
    assert!(names_key(
        "`material.types[1].fraction`: 1.5 is out of range",
        "material.types[1].fraction"
    ));
    assert!(names_key("`mesh`: missing field `q`", "mesh.q"));
    assert!(names_key("`.`: missing field `mesh`", "mesh"));
    assert!(!names_key(
        "`sampler.schedule.t_end`: needs t_start > 0",
        "sampler.schedule.t_start"
    ));
    assert!(!names_key("`material.eps`: bad", "material.kappa"));
}
