//! Reading a study file: `Study::parse`, one function per section (the
//! study's own fields, each experiment, each probe, each reference and its
//! pressure measures). Every problem is collected with its line and field
//! before any case runs.

use super::*;
use isph_harness::case_file;

/// The study file being read: its name and text (for lines), the folder
/// its relative paths start from, and the folder reports name paths against.
struct Src<'a> {
    file: &'a Path,
    text: &'a str,
    dir: PathBuf,
    root: &'a Path,
}

impl Src<'_> {
    fn at(&self, span: std::ops::Range<usize>) -> usize {
        line_of(self.text, span.start)
    }
    fn err(&self, span: std::ops::Range<usize>, field: &str, msg: String) -> StudyError {
        StudyError::new(self.file, msg)
            .at_line(self.at(span))
            .field(field)
    }
}

impl Study {
    /// The study file relative to the root, for reports.
    pub fn display_path(&self) -> String {
        rel_display(&self.root, &self.file)
    }

    /// Read and check a study file; `root` is the folder reports name paths
    /// against (the repository).
    pub fn load(file: &Path, root: &Path) -> Result<Study, StudyErrors> {
        let text = std::fs::read_to_string(file)
            .map_err(|e| StudyError::new(file, format!("cannot read study file: {e}")))?;
        Study::parse(file, &text, root)
    }

    pub fn parse(file: &Path, text: &str, root: &Path) -> Result<Study, StudyErrors> {
        let raw: RawStudy = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
        let src = Src {
            file,
            text,
            dir: file.parent().unwrap_or(Path::new(".")).to_path_buf(),
            root,
        };
        let mut errs = Vec::new();
        check_name(&src, &raw.name, &mut errs);
        check_spacings(&src, &raw.spacings_m, "spacings_m", &mut errs);
        if let Some(q) = &raw.quick_spacings_m {
            check_spacings(&src, q, "quick_spacings_m", &mut errs);
        }
        let kernels = kernels(&src, &raw.kernels, &mut errs);
        let study_end = end_time(
            &src,
            raw.end_time_s.as_ref(),
            "end_time_s".into(),
            &mut errs,
        );
        check_convergence(&src, &raw.convergence, &mut errs);
        let paper_tables = paper_tables(&src, raw.paper_tables.as_deref(), &mut errs);
        let sweeps = sweeps(&src, &raw.overrides, &mut errs);
        if raw.experiments.get_ref().is_empty() {
            errs.push(src.err(
                raw.experiments.span(),
                "experiment",
                "no [[experiment]]; allowed: one or more".into(),
            ));
        }
        let mut experiments = Vec::new();
        let mut keys = Vec::new();
        for (ei, re) in raw.experiments.get_ref().iter().enumerate() {
            let key = re.key.get_ref().clone();
            if keys.contains(&key) {
                errs.push(src.err(
                    re.key.span(),
                    &format!("experiment[{ei}].key"),
                    format!("'{key}' is used twice"),
                ));
            }
            keys.push(key.clone());
            if let Some(e) = experiment(&src, ei, key, re, &sweeps, &raw.overrides, &mut errs) {
                experiments.push(e);
            }
        }
        if !errs.is_empty() {
            return Err(StudyErrors(errs));
        }
        let spacings_m = raw.spacings_m.into_inner();
        let quick_spacings_m = match raw.quick_spacings_m {
            Some(q) => q.into_inner(),
            None => two_coarsest(&spacings_m),
        };
        Ok(Study {
            name: raw.name,
            description: raw.description,
            file: file.to_path_buf(),
            root: root.to_path_buf(),
            spacings_m,
            quick_spacings_m,
            kernels,
            end_time_s: study_end,
            paper_tables,
            sweeps,
            convergence: raw.convergence,
            report_text: raw.report,
            experiments,
        })
    }
}

/// The default quick spacings: the two coarsest.
fn two_coarsest(spacings: &[f64]) -> Vec<f64> {
    let mut s = spacings.to_vec();
    s.sort_by(|a, b| b.total_cmp(a));
    s.truncate(2);
    s
}

/// `name`: letters, digits, '_' and '-'.
fn check_name(src: &Src, name: &str, errs: &mut Vec<StudyError>) {
    if name.trim().is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        errs.push(
            StudyError::new(
                src.file,
                format!("is '{}'; allowed: letters, digits, '_' and '-'", name),
            )
            .field("name"),
        );
    }
}

/// `spacings_m`, `quick_spacings_m`: distinct spacings in m, 0 < dr < 1.
fn check_spacings(src: &Src, v: &Spanned<Vec<f64>>, field: &str, errs: &mut Vec<StudyError>) {
    if v.get_ref().is_empty() {
        errs.push(src.err(
            v.span(),
            field,
            "is empty; allowed: at least one spacing".into(),
        ));
    }
    for (k, d) in v.get_ref().iter().enumerate() {
        if let Some(m) = case_file::spacing_error(*d) {
            errs.push(src.err(v.span(), &format!("{field}[{k}]"), m));
        }
    }
    let mut s = v.get_ref().clone();
    s.sort_by(f64::total_cmp);
    s.dedup();
    if s.len() != v.get_ref().len() {
        errs.push(src.err(v.span(), field, "lists a spacing twice".into()));
    }
}

/// `kernels`: known names, each once.
fn kernels(src: &Src, names: &[Spanned<String>], errs: &mut Vec<StudyError>) -> Vec<KernelKind> {
    let mut kernels = Vec::new();
    for (k, name) in names.iter().enumerate() {
        match name.get_ref().parse::<KernelKind>() {
            Ok(kind) if kernels.contains(&kind) => errs.push(src.err(
                name.span(),
                &format!("kernels[{k}]"),
                format!("'{}' is listed twice", name.get_ref()),
            )),
            Ok(kind) => kernels.push(kind),
            Err(msg) => errs.push(src.err(name.span(), &format!("kernels[{k}]"), msg)),
        }
    }
    if names.is_empty() {
        errs.push(
            StudyError::new(
                src.file,
                "is empty; allowed: cubic, beta, quintic, wendland",
            )
            .field("kernels"),
        );
    }
    kernels
}

/// `end_time_s` of the study or of an experiment.
fn end_time(
    src: &Src,
    v: Option<&toml::Value>,
    field: String,
    errs: &mut Vec<StudyError>,
) -> Option<EndTime> {
    match v.map(EndTime::parse).transpose() {
        Ok(e) => e,
        Err(m) => {
            errs.push(StudyError::new(src.file, m).field(field));
            None
        }
    }
}

/// `[convergence]`: the order band and the asymptotic tolerance.
fn check_convergence(src: &Src, c: &ConvergenceSettings, errs: &mut Vec<StudyError>) {
    let [lo, hi] = c.order_band;
    if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
        errs.push(
            StudyError::new(
                src.file,
                format!("is [{lo}, {hi}]; allowed: [lo, hi] with 0 <= lo < hi"),
            )
            .field("convergence.order_band"),
        );
    }
    let tol = c.asymptotic_tolerance;
    if !(tol.is_finite() && tol > 0.0) {
        errs.push(
            StudyError::new(src.file, format!("is {tol}; allowed: > 0"))
                .field("convergence.asymptotic_tolerance"),
        );
    }
}

/// `paper_tables`: a readable JSON file.
fn paper_tables(src: &Src, p: Option<&str>, errs: &mut Vec<StudyError>) -> Option<PathBuf> {
    let paper_tables = p.map(|p| src.dir.join(p));
    if let Some(p) = &paper_tables {
        match std::fs::read_to_string(p) {
            Err(e) => errs.push(
                StudyError::new(src.file, format!("cannot read {}: {e}", p.display()))
                    .field("paper_tables"),
            ),
            Ok(s) => {
                if let Err(e) = serde_json::from_str::<serde_json::Value>(&s) {
                    errs.push(StudyError::new(p, format!("not valid JSON: {e}")).at_line(e.line()));
                }
            }
        }
    }
    paper_tables
}

/// `[overrides]`: the sweeps, each a non-empty list.
fn sweeps(
    src: &Src,
    overrides: &BTreeMap<Spanned<String>, Spanned<Vec<toml::Value>>>,
    errs: &mut Vec<StudyError>,
) -> Vec<(String, Vec<toml::Value>)> {
    let mut sweeps = Vec::new();
    for (key, values) in overrides {
        if values.get_ref().is_empty() {
            errs.push(src.err(
                values.span(),
                &format!("overrides.{}", key.get_ref()),
                "is an empty list; allowed: one or more values to sweep".into(),
            ));
        }
        sweeps.push((key.get_ref().clone(), values.get_ref().clone()));
    }
    sweeps
}

/// One `[[experiment]]`: its scene after its overrides, every sweep value
/// applied to it, its probes; None if its scene cannot be read.
fn experiment(
    src: &Src,
    ei: usize,
    key: String,
    re: &RawExperiment,
    sweeps: &[(String, Vec<toml::Value>)],
    raw_overrides: &BTreeMap<Spanned<String>, Spanned<Vec<toml::Value>>>,
    errs: &mut Vec<StudyError>,
) -> Option<Experiment> {
    let ef = |f: &str| format!("experiment[{ei}].{f}");
    let scene_file = src.dir.join(re.scene.get_ref());
    let scene_text = match std::fs::read_to_string(&scene_file) {
        Ok(t) => t,
        Err(e) => {
            errs.push(src.err(
                re.scene.span(),
                &ef("scene"),
                format!("cannot read scene file {}: {e}", scene_file.display()),
            ));
            return None;
        }
    };
    // A parse of the scene file itself first, for its own line numbers.
    if let Err(e) = toml::from_str::<Scene>(&scene_text) {
        errs.push(toml_error(&scene_file, &scene_text, &e));
        return None;
    }
    let mut base: toml::Table = toml::from_str(&scene_text).expect("parsed above");
    let mut fixed = Vec::new();
    for (k, v) in &re.overrides {
        if let Err(m) = set_dotted(&mut base, k.get_ref(), v.get_ref().clone()) {
            errs.push(src.err(k.span(), &ef(&format!("overrides.{}", k.get_ref())), m));
        }
        fixed.push((k.get_ref().clone(), v.get_ref().clone()));
    }
    let exp_end = end_time(src, re.end_time_s.as_ref(), ef("end_time_s"), errs);
    let scene = match scene_from_table(&base) {
        Ok(s) => s,
        Err(m) => {
            errs.push(src.err(
                re.scene.span(),
                &ef("overrides"),
                format!(
                    "scene {} after the experiment's overrides: {m}",
                    scene_file.display()
                ),
            ));
            return None;
        }
    };
    // Every sweep value must give a valid scene.
    for ((key, values), (rk, rv)) in sweeps.iter().zip(raw_overrides) {
        for (vi, v) in values.iter().enumerate() {
            let mut t = base.clone();
            let r =
                set_dotted(&mut t, key, v.clone()).and_then(|_| scene_from_table(&t).map(|_| ()));
            if let Err(m) = r {
                errs.push(src.err(
                    rk.span().start..rv.span().end,
                    &format!("overrides.{key}[{vi}]"),
                    format!("value {v} in scene {}: {m}", scene_file.display()),
                ));
            }
        }
    }
    let names = scene.probe_names();
    let probes = re
        .probes
        .iter()
        .enumerate()
        .map(|(pi, rp)| {
            probe(
                src,
                &format!("experiment[{ei}].probe[{pi}]"),
                rp,
                &names,
                &scene_file,
                errs,
            )
        })
        .collect();
    Some(Experiment {
        key,
        title: re.title.clone(),
        display_scene: rel_display(src.root, &scene_file),
        scene_file,
        base,
        scene,
        end_time_s: exp_end,
        fixed_overrides: fixed,
        paper: re.paper.clone(),
        probes,
        spacings_m: re.spacings_m.clone(),
        quick_spacings_m: (re.quick_spacings_m.clone())
            .or_else(|| re.spacings_m.as_deref().map(two_coarsest)),
        exact: re.exact.clone(),
    })
}

/// One `[[experiment.probe]]` (field paths start with `prefix`): a probe
/// of the scene, its references, one primary at most, names used once.
fn probe(
    src: &Src,
    prefix: &str,
    rp: &RawProbe,
    names: &[String],
    scene_file: &Path,
    errs: &mut Vec<StudyError>,
) -> ProbeSpec {
    let pf = |f: &str| format!("{prefix}.{f}");
    if !names.contains(rp.name.get_ref()) {
        errs.push(src.err(
            rp.name.span(),
            &pf("name"),
            format!(
                "unknown probe '{}'; scene {} has: {}",
                rp.name.get_ref(),
                scene_file.display(),
                names.join(", ")
            ),
        ));
    }
    let refs: Vec<Reference> = rp
        .references
        .iter()
        .enumerate()
        .filter_map(|(ri, rr)| {
            reference(
                src,
                &format!("{prefix}.reference[{ri}]"),
                rr,
                rp.name.get_ref(),
                errs,
            )
        })
        .collect();
    if refs.iter().filter(|r| r.role == Role::Primary).count() > 1 {
        errs.push(src.err(
            rp.name.span(),
            &pf("reference"),
            "more than one reference has role \"primary\"".into(),
        ));
    }
    let mut seen = Vec::new();
    for r in &refs {
        if seen.contains(&&r.name) {
            errs.push(src.err(
                rp.name.span(),
                &pf("reference"),
                format!("reference name '{}' is used twice", r.name),
            ));
        }
        seen.push(&r.name);
    }
    ProbeSpec {
        name: rp.name.get_ref().clone(),
        label: rp.label.clone(),
        paper_row: rp.paper_row.clone(),
        no_reference: rp.no_reference.clone(),
        references: refs,
    }
}

/// One `[[experiment.probe.reference]]` (field paths start with `prefix`)
/// of probe `probe_name`: units, role, the series read and checked; None
/// if any of them is wrong.
fn reference(
    src: &Src,
    prefix: &str,
    rr: &RawReference,
    probe_name: &str,
    errs: &mut Vec<StudyError>,
) -> Option<Reference> {
    let rf = |f: &str| format!("{prefix}.{f}");
    // The units as every case file reads them (`isph_harness::case_file`).
    let tu = case_file::time_unit(rr.time_unit.get_ref())
        .map_err(|m| errs.push(src.err(rr.time_unit.span(), &rf("time_unit"), m)))
        .ok();
    let vu = case_file::value_unit(rr.value_unit.get_ref())
        .map_err(|m| errs.push(src.err(rr.value_unit.span(), &rf("value_unit"), m)))
        .ok();
    check_pressure(src, rr, vu, probe_name, &rf, errs);
    let role = match rr.role.get_ref().as_str() {
        "primary" => Some(Role::Primary),
        "secondary" => Some(Role::Secondary),
        "peer" => Some(Role::Peer),
        other => {
            errs.push(src.err(
                rr.role.span(),
                &rf("role"),
                format!("unknown role '{other}'; allowed: \"primary\" (scored, used in the paper tables), \"secondary\" (scored), \"peer\" (another model: plotted, never scored)"),
            ));
            None
        }
    };
    let path = src.dir.join(rr.file.get_ref());
    let series = RefTable::load(&path).and_then(|t| {
        let (ts, vs) = t.series_with(
            rr.time_column.get_ref(),
            rr.value_column.get_ref(),
            vu.is_some_and(ValueUnit::is_pressure),
        )?;
        Ok((t, ts, vs))
    });
    let (table, ts, vs) = match series {
        Ok(x) => x,
        Err(e) => {
            let mut e2 = e.clone();
            e2.message = format!(
                "{} (named by {}:{} {})",
                e.message,
                src.file.display(),
                src.at(rr.file.span()),
                rf("file")
            );
            errs.push(e2);
            return None;
        }
    };
    let (Some(tu), Some(vu), Some(role)) = (tu, vu, role) else {
        return None;
    };
    Some(Reference {
        name: rr.name.clone(),
        display_file: rel_display(src.root, &path),
        file: path,
        time_column: rr.time_column.get_ref().clone(),
        value_column: rr.value_column.get_ref().clone(),
        time_unit: tu,
        value_unit: vu,
        role,
        window: rr.window.clone(),
        note: rr.note.clone(),
        pressure: rr.pressure.as_ref().map(|p| p.get_ref().clone()),
        comments: table.comments,
        t: ts,
        v: vs,
    })
}

/// A pressure unit for a pressure probe, a length unit for a length probe;
/// the pressure measures with a pressure unit only, and always with one.
fn check_pressure(
    src: &Src,
    rr: &RawReference,
    vu: Option<ValueUnit>,
    probe_name: &str,
    rf: &dyn Fn(&str) -> String,
    errs: &mut Vec<StudyError>,
) {
    let probe_is_pressure = probe_name.ends_with("_pa");
    if let Some(u) = vu {
        if u.is_pressure() != probe_is_pressure {
            errs.push(src.err(
                rr.value_unit.span(),
                &rf("value_unit"),
                format!(
                    "'{}' is a {} unit, but probe '{}' records a {}; allowed: {}",
                    rr.value_unit.get_ref(),
                    if u.is_pressure() {
                        "pressure"
                    } else {
                        "length"
                    },
                    probe_name,
                    if probe_is_pressure {
                        "pressure (Pa)"
                    } else {
                        "length (m)"
                    },
                    ValueUnit::ALLOWED
                ),
            ));
        }
        if u.is_pressure() && rr.window.below_right_wall {
            errs.push(src.err(
                rr.value_unit.span(),
                &rf("window.below_right_wall"),
                "applies to a length (a front position), not to a pressure".into(),
            ));
        }
        match (&rr.pressure, u.is_pressure()) {
            (None, true) => errs.push(src.err(
                rr.value_unit.span(),
                &rf("pressure"),
                "is missing: a pressure reference is scored by impact measures (its MRE is undefined, the signal crosses zero); give pressure = { arrival_fraction = 0.5, peak_window = 0.5, filter_width = 0.1, plateau = [3.5, 5.5] } (times in the reference's time unit)".into(),
            )),
            (Some(ps), false) => errs.push(src.err(
                ps.span(),
                &rf("pressure"),
                format!(
                    "is for a pressure reference; value unit '{}' is a length",
                    rr.value_unit.get_ref()
                ),
            )),
            (Some(ps), true) => {
                let ps_span = ps.span();
                let ps = ps.get_ref();
                let mut bad = |field: &str, msg: String| {
                    errs.push(src.err(
                        ps_span.clone(),
                        &rf(&format!("pressure.{field}")),
                        msg,
                    ))
                };
                let pos = |x: f64| x.is_finite() && x > 0.0;
                if !pos(ps.arrival_fraction) {
                    bad("arrival_fraction", format!("is {}; allowed: > 0 (a fraction of rho g H)", ps.arrival_fraction));
                }
                if !pos(ps.peak_window) {
                    bad("peak_window", format!("is {}; allowed: > 0", ps.peak_window));
                }
                if !pos(ps.filter_width) {
                    bad("filter_width", format!("is {}; allowed: > 0", ps.filter_width));
                }
                let [a, b] = ps.plateau;
                if !(a.is_finite() && b.is_finite() && a < b) {
                    bad("plateau", format!("is [{a}, {b}]; allowed: [start, end] with start < end"));
                }
            }
            (None, false) => {}
        }
    }
}

fn toml_error(file: &Path, text: &str, e: &toml::de::Error) -> StudyError {
    let line = e.span().map(|s| line_of(text, s.start));
    let err = StudyError::new(file, e.message().trim().to_string()).with_line(line);
    // A value of the wrong type: name the key on that line too.
    match line.and_then(|l| isph_io::locate::field_at_line(text, l)) {
        Some(field) => err.field(field),
        None => err,
    }
}

fn rel_display(root: &Path, p: &Path) -> String {
    let canon = |p: &Path| p.canonicalize().unwrap_or_else(|_| p.to_path_buf());
    let (r, q) = (canon(root), canon(p));
    q.strip_prefix(&r)
        .map(|x| x.display().to_string())
        .unwrap_or_else(|_| p.display().to_string())
}
