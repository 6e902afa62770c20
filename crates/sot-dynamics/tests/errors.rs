//! Bad input gives the right typed error, never a panic.

use sot_dynamics::{Data, DynamicsError, Model, ModelError, RootJoint, algorithm, load_urdf_str};

const ARM: &str = r#"<robot name="arm">
  <link name="a"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="b"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <joint name="j" type="TYPE"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>EXTRA
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"#;

fn arm(kind: &str, extra: &str) -> String {
    ARM.replace("TYPE", kind).replace("EXTRA", extra)
}

#[test]
fn missing_file_is_an_io_error() {
    let e = Model::from_urdf_file("/no/such/robot.urdf", RootJoint::Fixed).unwrap_err();
    assert!(matches!(e, ModelError::Io { .. }), "{e}");
}

#[test]
fn malformed_urdf_is_reported() {
    let e = Model::from_urdf_str("<robot name='x'><link name='a'>", RootJoint::Fixed).unwrap_err();
    assert!(matches!(e, ModelError::MalformedUrdf(_)), "{e}");
}

#[test]
fn mimic_joint_is_rejected() {
    let e = Model::from_urdf_str(
        &arm("revolute", r#"<mimic joint="j" multiplier="2"/>"#),
        RootJoint::Fixed,
    )
    .unwrap_err();
    assert!(
        matches!(e, ModelError::MimicJoint { ref joint } if joint == "j"),
        "{e}"
    );
}

#[test]
fn floating_and_planar_joints_are_rejected() {
    for kind in ["floating", "planar"] {
        let e = Model::from_urdf_str(&arm(kind, ""), RootJoint::Fixed).unwrap_err();
        assert!(matches!(e, ModelError::UnsupportedJoint { .. }), "{e}");
    }
}

#[test]
fn unknown_link_and_cycles_are_rejected() {
    let bad = arm("revolute", "").replace(r#"<child link="b"/>"#, r#"<child link="zz"/>"#);
    let e = Model::from_urdf_str(&bad, RootJoint::Fixed).unwrap_err();
    assert!(matches!(e, ModelError::UnknownLink { .. }), "{e}");
    let two_roots = arm("revolute", "").replace("</robot>", r#"<link name="c"/></robot>"#);
    let e = Model::from_urdf_str(&two_roots, RootJoint::Fixed).unwrap_err();
    assert!(matches!(e, ModelError::NotATree(_)), "{e}");
}

#[test]
fn invalid_inertia_is_rejected() {
    let bad = arm("revolute", "").replacen(r#"ixx="0.1""#, r#"ixx="1.0""#, 1); // 1.0 > 0.1 + 0.1
    let e = Model::from_urdf_str(&bad, RootJoint::Fixed).unwrap_err();
    assert!(
        matches!(e, ModelError::InvalidInertia { ref link, .. } if link == "a"),
        "{e}"
    );
    let neg = arm("revolute", "").replacen(r#"<mass value="1"/>"#, r#"<mass value="-1"/>"#, 1);
    assert!(matches!(
        Model::from_urdf_str(&neg, RootJoint::Fixed),
        Err(ModelError::InvalidInertia { .. })
    ));
}

#[test]
fn zero_axis_is_rejected() {
    let bad = arm("revolute", "").replace(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 0"/>"#);
    assert!(matches!(
        Model::from_urdf_str(&bad, RootJoint::Fixed),
        Err(ModelError::InvalidAxis { .. })
    ));
}

#[test]
fn sidecar_errors_name_the_problem() {
    let p = std::path::Path::new("arm.dynamics.toml");
    let e = load_urdf_str(
        &arm("revolute", ""),
        RootJoint::Fixed,
        Some((p, "[joints]\nnope = { armature = 1.0 }")),
    )
    .unwrap_err();
    assert!(
        matches!(e, ModelError::Sidecar { ref message, .. } if message.contains("nope")),
        "{e}"
    );
    let e = load_urdf_str(
        &arm("revolute", ""),
        RootJoint::Fixed,
        Some((p, "[default]\narmature = -1.0")),
    )
    .unwrap_err();
    assert!(matches!(e, ModelError::Sidecar { .. }), "{e}");
    let e = load_urdf_str(
        &arm("revolute", ""),
        RootJoint::Fixed,
        Some((p, "[default\n")),
    )
    .unwrap_err();
    assert!(matches!(e, ModelError::Sidecar { .. }), "{e}");
    let m = load_urdf_str(
        &arm("revolute", ""),
        RootJoint::Fixed,
        Some((p, "[default]\narmature = 0.5\ndamping = 0.1")),
    )
    .unwrap();
    assert_eq!(m.armature(), &[0.5]);
    assert_eq!(m.damping(), &[0.1]);
}

#[test]
fn wrong_lengths_and_nan_are_typed_errors() {
    let model = Model::from_urdf_str(&arm("revolute", ""), RootJoint::FreeFlyer).unwrap();
    let mut data = Data::new(&model);
    let q = sot_dynamics::configuration::neutral(&model);
    let v = vec![0.0; model.nv];
    let e = algorithm::rnea(&model, &mut data, &q[..3], &v, &v).unwrap_err();
    assert_eq!(
        e,
        DynamicsError::DimensionMismatch {
            what: "q",
            expected: 8,
            got: 3
        }
    );
    let e = algorithm::aba(&model, &mut data, &q, &v, &v[..2]).unwrap_err();
    assert!(matches!(
        e,
        DynamicsError::DimensionMismatch { what: "tau", .. }
    ));
    let mut bad = v.clone();
    bad[4] = f64::NAN;
    let e = algorithm::rnea(&model, &mut data, &q, &bad, &v).unwrap_err();
    assert_eq!(
        e,
        DynamicsError::NonFinite {
            what: "v",
            index: 4
        }
    );
    let e = algorithm::crba(&model, &mut data, &[f64::INFINITY; 8]).unwrap_err();
    assert_eq!(
        e,
        DynamicsError::NonFinite {
            what: "q",
            index: 0
        }
    );
    let mut j = nalgebra::DMatrix::zeros(6, 3);
    let e = algorithm::frame_jacobian(
        &model,
        &data,
        0,
        sot_dynamics::ReferenceFrame::World,
        &mut j,
    )
    .unwrap_err();
    assert!(matches!(e, DynamicsError::ShapeMismatch { .. }));
    let mut j = nalgebra::DMatrix::zeros(6, model.nv);
    let e = algorithm::frame_jacobian(
        &model,
        &data,
        999,
        sot_dynamics::ReferenceFrame::World,
        &mut j,
    )
    .unwrap_err();
    assert_eq!(e, DynamicsError::UnknownFrame(999));
    let mut x = vec![0.0; model.nv];
    assert!(
        algorithm::cholesky::solve(&model, &data, &mut x).is_err(),
        "solve before decompose"
    );
}
