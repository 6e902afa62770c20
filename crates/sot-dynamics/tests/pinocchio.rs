//! Every algorithm against Pinocchio 4.1 on committed fixtures (see
//! scripts/reference/sot-dynamics/make_fixtures.py): |a − b| ≤ 1e-9 (1 + |b|), ABA 1e-8.

use nalgebra::DMatrix;
use serde_json::Value;
use sot_dynamics::{Data, FrameKind, Model, ReferenceFrame, RootJoint, algorithm};

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn load(name: &str) -> Value {
    let p = root().join(format!("datasets/fixtures/sot-dynamics/{name}.json"));
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn vecf(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn mat(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(vecf).collect()
}

#[track_caller]
fn close(what: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol * (1.0 + want.abs()),
        "{what}: got {got}, Pinocchio {want}"
    );
}

fn close_vec(what: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        close(&format!("{what}[{i}]"), *g, *w, tol);
    }
}

fn close_mat(what: &str, got: &DMatrix<f64>, want: &[Vec<f64>], tol: f64) {
    assert_eq!(got.nrows(), want.len(), "{what}: rows");
    for (r, row) in want.iter().enumerate() {
        assert_eq!(got.ncols(), row.len(), "{what}: cols");
        for (c, w) in row.iter().enumerate() {
            close(&format!("{what}[{r},{c}]"), got[(r, c)], *w, tol);
        }
    }
}

fn check_model(name: &str) {
    let fx = load(name);
    let urdf = root().join(fx["urdf"].as_str().unwrap());
    let rootj = if fx["free_flyer"].as_bool().unwrap() {
        RootJoint::FreeFlyer
    } else {
        RootJoint::Fixed
    };
    let mut model = Model::from_urdf_file(&urdf, rootj).unwrap();
    let arm = vecf(&fx["armature"]);
    if fx["armature_from_sidecar"].as_bool().unwrap() {
        close_vec("armature from the sidecar", model.armature(), &arm, 0.0);
    } else {
        model = model.with_armature(&arm).unwrap();
    }
    assert!(
        arm.iter().any(|a| *a > 0.0),
        "the fixture must exercise armature"
    );
    assert_eq!(model.nq as u64, fx["nq"].as_u64().unwrap());
    assert_eq!(model.nv as u64, fx["nv"].as_u64().unwrap());
    let names: Vec<String> = fx["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_owned())
        .collect();
    assert_eq!(model.joint_names(), names.as_slice(), "joint order");
    close(
        "mass",
        model.total_mass(),
        fx["mass"].as_f64().unwrap(),
        1e-12,
    );
    let mut data = Data::new(&model);
    let nv = model.nv;
    let mut jac = DMatrix::zeros(6, nv);
    let states = fx["states"].as_array().unwrap();
    assert!(states.len() >= 20);
    for (k, s) in states.iter().enumerate() {
        let (q, v, a, tau) = (vecf(&s["q"]), vecf(&s["v"]), vecf(&s["a"]), vecf(&s["tau"]));
        let m = algorithm::crba(&model, &mut data, &q).unwrap();
        close_mat(
            &format!("{name}#{k} mass matrix"),
            m,
            &mat(&s["mass_matrix"]),
            1e-9,
        );
        let b = algorithm::nonlinear_effects(&model, &mut data, &q, &v).unwrap();
        close_vec(
            &format!("{name}#{k} nle"),
            b.as_slice(),
            &vecf(&s["nle"]),
            1e-9,
        );
        let t = algorithm::rnea(&model, &mut data, &q, &v, &a).unwrap();
        close_vec(
            &format!("{name}#{k} rnea"),
            t.as_slice(),
            &vecf(&s["rnea"]),
            1e-9,
        );
        let dd = algorithm::aba(&model, &mut data, &q, &v, &tau).unwrap();
        close_vec(
            &format!("{name}#{k} aba"),
            dd.as_slice(),
            &vecf(&s["aba"]),
            1e-8,
        );
        let c = algorithm::center_of_mass(&model, &mut data, &q, Some(&v)).unwrap();
        close_vec(
            &format!("{name}#{k} com"),
            c.as_slice(),
            &vecf(&s["com"]),
            1e-9,
        );
        close_vec(
            &format!("{name}#{k} vcom"),
            data.vcom.as_slice(),
            &vecf(&s["vcom"]),
            1e-9,
        );
        let jc = algorithm::com_jacobian(&model, &mut data, &q)
            .unwrap()
            .clone();
        let want = mat(&s["com_jacobian"]);
        for r in 0..3 {
            for col in 0..nv {
                close(
                    &format!("{name}#{k} Jcom[{r},{col}]"),
                    jc[(r, col)],
                    want[r][col],
                    1e-9,
                );
            }
        }
        // Placements of every frame, by name and kind.
        algorithm::forward_kinematics_placements(&model, &mut data, &q).unwrap();
        algorithm::update_frame_placements(&model, &mut data);
        let placements = s["placements"].as_object().unwrap();
        let mut checked = 0;
        for (key, p) in placements {
            let (fname, kind) = key.split_once('@').unwrap();
            let kind = match kind {
                "BODY" => FrameKind::Body,
                "JOINT" => FrameKind::Joint,
                "FIXED_JOINT" => FrameKind::FixedJoint,
                other => panic!("unexpected frame type {other}"),
            };
            if fname == "base" && kind == FrameKind::Body && rootj == RootJoint::Fixed {
                // Welded root link: Pinocchio attaches it to the universe, as we do.
            }
            let id = model
                .frame_id_of_kind(fname, kind)
                .unwrap_or_else(|| panic!("frame {key} missing"));
            let m = &data.o_m_f[id];
            close_vec(
                &format!("{key} translation"),
                m.translation.as_slice(),
                &vecf(&p["translation"]),
                1e-9,
            );
            let qw = vecf(&p["quaternion"]);
            let ours = m.quaternion();
            let ours = [ours.i, ours.j, ours.k, ours.w];
            let sign = if ours.iter().zip(&qw).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
                -1.0
            } else {
                1.0
            };
            let ours: Vec<f64> = ours.iter().map(|x| x * sign).collect();
            close_vec(&format!("{key} quaternion"), &ours, &qw, 1e-9);
            checked += 1;
        }
        assert_eq!(checked, model.frames().len(), "every frame compared");
        // Jacobians and drifts.
        algorithm::compute_all_terms(&model, &mut data, &q, &v).unwrap();
        for (fname, e) in s["frames"].as_object().unwrap() {
            let id = model.frame_id_of_kind(fname, FrameKind::Body).unwrap();
            for (key, rf) in [
                ("jacobian_local", ReferenceFrame::Local),
                ("jacobian_world", ReferenceFrame::World),
                (
                    "jacobian_local_world_aligned",
                    ReferenceFrame::LocalWorldAligned,
                ),
            ] {
                algorithm::frame_jacobian(&model, &data, id, rf, &mut jac).unwrap();
                close_mat(
                    &format!("{name}#{k} {fname} {key}"),
                    &jac,
                    &mat(&e[key]),
                    1e-9,
                );
            }
            for (key, rf) in [
                ("local", ReferenceFrame::Local),
                ("local_world_aligned", ReferenceFrame::LocalWorldAligned),
            ] {
                let sp = algorithm::frame_acceleration(&model, &data, id, rf).unwrap();
                close_vec(
                    &format!("{name}#{k} {fname} spatial drift {key}"),
                    sp.to_vector().as_slice(),
                    &vecf(&e[&format!("drift_spatial_{key}")]),
                    1e-9,
                );
                let cl = algorithm::frame_classical_acceleration(&model, &data, id, rf).unwrap();
                close_vec(
                    &format!("{name}#{k} {fname} classical drift {key}"),
                    cl.to_vector().as_slice(),
                    &vecf(&e[&format!("drift_classical_{key}")]),
                    1e-9,
                );
            }
        }
        // compute_all_terms agrees with the single algorithms.
        close_mat(
            &format!("{name}#{k} all-terms mass matrix"),
            &data.mass_matrix,
            &mat(&s["mass_matrix"]),
            1e-9,
        );
        close_vec(
            &format!("{name}#{k} all-terms nle"),
            data.nle.as_slice(),
            &vecf(&s["nle"]),
            1e-9,
        );
        close_vec(
            &format!("{name}#{k} all-terms com"),
            data.com.as_slice(),
            &vecf(&s["com"]),
            1e-9,
        );
    }
}

#[test]
fn hrp2_free_flyer_matches_pinocchio() {
    check_model("hrp2");
}

#[test]
fn branchy_fixed_base_matches_pinocchio() {
    check_model("branchy_fixed");
}

#[test]
fn branchy_free_flyer_matches_pinocchio() {
    check_model("branchy_free");
}

#[test]
fn fixtures_record_the_pinocchio_version() {
    assert_eq!(load("hrp2")["pinocchio_version"].as_str(), Some("4.1.0"));
}
