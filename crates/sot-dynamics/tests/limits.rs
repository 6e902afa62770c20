//! `Model::position_limits`: the URDF's bounds for revolute and prismatic joints only.

use sot_dynamics::{Model, RootJoint};

const ARM: &str = r#"<robot name="arm">
  <link name="a"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="b"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <joint name="j" type="TYPE"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="1.25" effort="1" velocity="1"/></joint>
</robot>"#;

#[test]
fn position_limits_are_those_of_bounded_one_dof_joints() {
    for (kind, want) in [
        ("revolute", Some((-0.5, 1.25))),
        ("prismatic", Some((-0.5, 1.25))),
        ("continuous", None),
    ] {
        let m = Model::from_urdf_str(&ARM.replace("TYPE", kind), RootJoint::FreeFlyer).unwrap();
        let j = m.joint_id("j").unwrap();
        assert_eq!(m.position_limits(j), want, "{kind}");
        // The free-flyer root has no position bounds.
        let root = m.parent(j);
        assert_ne!(root, 0, "the root joint, not the universe");
        assert_eq!(m.position_limits(root), None, "{kind} root");
    }
}
