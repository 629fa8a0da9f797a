//! The robot's bodies in the MJCF: the UR3e's links (capsules, inertias, joints) and the 2F-85
//! (see the parent module for the modelling choices).
use super::{ArmPlacement, f, full_inertia, names, pose_attrs, v3};
use crate::gripper as g;
use crate::ur3e;
use glam::{DMat3, DMat4, DVec3};
use std::fmt::Write;

/// Inertia of a solid cylinder of mass `m`, radius `r`, length `l` along the unit `axis`, about
/// its centre (kg·m²).
fn cylinder_inertia(m: f64, r: f64, l: f64, axis: DVec3) -> DMat3 {
    let ia = 0.5 * m * r * r;
    let ir = m * (3.0 * r * r + l * l) / 12.0;
    // I = ir (1 − a aᵀ) + ia a aᵀ
    let aat = DMat3::from_cols(axis * axis.x, axis * axis.y, axis * axis.z);
    (DMat3::IDENTITY - aat) * ir + aat * ia
}

/// Capsule radii of the arm links (m): UR3e joint housings are ≈ Ø 90 mm at the base and
/// shoulder, Ø 75 mm at the elbow and Ø 63 mm at the wrists (UR3e dimension drawing, rounded).
const LINK_RADIUS: [f64; 6] = [0.045, 0.045, 0.038, 0.032, 0.032, 0.032];
/// Armature (reflected rotor inertia) per joint, kg·m². Not published; estimated as motor
/// rotor inertia × gear ratio² for harmonic drives of ratio ≈ 100 (size 1: 5e-6 kg·m² rotor,
/// wrists: 2e-6), which is also what keeps the stiff position loops well-conditioned.
const ARMATURE: [f64; 6] = [0.05, 0.05, 0.05, 0.02, 0.02, 0.02];
/// Position gains, N·m/rad: high enough that the arm follows its trajectory within a few mrad,
/// low enough that kp·dt²/I stays far inside the stability limit. Damping is critical
/// (`dampratio` 1 at the reference configuration), so steps do not overshoot.
pub(super) const KP: [f64; 6] = [2500.0, 2500.0, 1500.0, 500.0, 500.0, 300.0];

/// Writes the 2F-85 body at `indent`, with its own free joint when `floating`.
pub(super) fn write_gripper(x: &mut String, indent: &str, floating: bool) {
    let tip = g::TIP_X;
    let pad_c = tip - 0.5 * g::PAD_LENGTH;
    let finger_len = tip - g::PALM_X;
    let _ = writeln!(
        x,
        "{indent}<body name=\"{}\" gravcomp=\"1\"{}>",
        names::GRIPPER_BODY,
        if floating { " childclass=\"robot\"" } else { "" }
    );
    if floating {
        let _ = writeln!(x, "{indent}  <freejoint name=\"{}\"/>", names::GRIPPER_BODY);
    }
    // Mass properties: base as a cylinder along x.
    let base_mass = g::MASS - 2.0 * g::FINGER_MASS;
    let ib = cylinder_inertia(base_mass, g::BASE_RADIUS, g::PALM_X, DVec3::X);
    let _ = writeln!(
        x,
        "{indent}  <inertial pos=\"{} 0 0\" mass=\"{}\" fullinertia=\"{}\"/>",
        f(0.5 * g::PALM_X),
        f(base_mass),
        full_inertia(&ib)
    );
    let _ = writeln!(
        x,
        "{indent}  <geom name=\"gripper_base\" class=\"robot\" type=\"cylinder\" fromto=\"0 0 0 {} 0 0\" size=\"{}\"/>",
        f(g::BASE_LENGTH),
        f(g::BASE_RADIUS)
    );
    let _ = writeln!(
        x,
        "{indent}  <geom name=\"gripper_palm\" class=\"robot\" type=\"box\" pos=\"{} 0 0\" size=\"{} {} {}\"/>",
        f(g::PALM_X - g::PALM_HALF[0]),
        f(g::PALM_HALF[0]),
        f(g::PALM_HALF[1]),
        f(g::PALM_HALF[2])
    );
    for (k, side) in [-1.0f64, 1.0].into_iter().enumerate() {
        // Finger body origin: the pad's inner face at the open position, y = side × stroke/2.
        let _ = writeln!(
            x,
            "{indent}  <body name=\"{}_link\" pos=\"0 {} 0\" gravcomp=\"1\">",
            names::FINGERS[k],
            f(side * 0.5 * g::STROKE)
        );
        let _ = writeln!(
            x,
            "{indent}    <joint name=\"{}\" class=\"finger\" axis=\"0 {} 0\" range=\"0 {}\"/>",
            names::FINGERS[k],
            f(-side),
            f(g::FINGER_TRAVEL)
        );
        let fy = side * (g::PAD_THICKNESS + 0.5 * g::FINGER_THICKNESS);
        let ifg = cylinder_inertia(g::FINGER_MASS, 0.01, finger_len, DVec3::X);
        let _ = writeln!(
            x,
            "{indent}    <inertial pos=\"{} {} 0\" mass=\"{}\" fullinertia=\"{}\"/>",
            f(g::PALM_X + 0.5 * finger_len),
            f(fy),
            f(g::FINGER_MASS),
            full_inertia(&ifg)
        );
        let _ = writeln!(
            x,
            "{indent}    <geom name=\"{}_body\" class=\"robot\" type=\"box\" pos=\"{} {} 0\" size=\"{} {} {}\"/>",
            names::FINGERS[k],
            f(g::PALM_X + 0.5 * finger_len),
            f(fy),
            f(0.5 * finger_len),
            f(0.5 * g::FINGER_THICKNESS),
            f(0.5 * g::PAD_WIDTH)
        );
        let _ = writeln!(
            x,
            "{indent}    <geom name=\"{}\" class=\"pad\" type=\"box\" pos=\"{} {} 0\" size=\"{} {} {}\"/>",
            names::PADS[k],
            f(pad_c),
            f(side * 0.5 * g::PAD_THICKNESS),
            f(0.5 * g::PAD_LENGTH),
            f(0.5 * g::PAD_THICKNESS),
            f(0.5 * g::PAD_WIDTH)
        );
        let _ = writeln!(x, "{indent}  </body>");
    }
    let _ = writeln!(x, "{indent}  <site name=\"tcp\" pos=\"{} 0 0\" size=\"0.004\"/>", f(pad_c));
    let _ = writeln!(x, "{indent}</body>");
}

/// Writes the UR3e at `placement` with the 2F-85 on its flange.
pub(super) fn write_arm(x: &mut String, placement: &ArmPlacement) {
    let wfb = placement.world_from_base();
    let _ = writeln!(x, "    <body name=\"{}\" childclass=\"robot\" {}>", names::ARM_BASE, pose_attrs(&wfb));
    // The fixed base casing (Ø 128 mm, UR3e base drawing) standing on the desk; static, so it never
    // makes contacts with the desk.
    let _ = writeln!(x, "      <geom name=\"base_casing\" type=\"cylinder\" size=\"0.064 0.04\" pos=\"0 0 0.04\"/>");
    let mut indent = String::from("      ");
    for i in 0..6 {
        // The body at its joint's home angle, the joint's ref there (see the module docs).
        let offset = if i == 0 { DMat4::IDENTITY } else { ur3e::dh_fixed(i - 1) };
        let at_home = offset * DMat4::from_rotation_z(ur3e::HOME[i]);
        let _ = writeln!(x, "{indent}<body name=\"link_{}\" {} gravcomp=\"1\">", i + 1, pose_attrs(&at_home));
        let fixed = ur3e::dh_fixed(i);
        let end = fixed.w_axis.truncate();
        // Centre of mass given in DH frame i (= this body's frame followed by the fixed part).
        let com = fixed.transform_point3(DVec3::from_array(ur3e::LINK_COM[i]));
        let len = end.length().max(0.08);
        let axis = if end.length() > 1e-9 { end / end.length() } else { DVec3::Z };
        let inertia = cylinder_inertia(ur3e::LINK_MASS[i], LINK_RADIUS[i], len, axis);
        let [lo, hi] = ur3e::JOINT_LIMITS[i];
        let _ = writeln!(
            x,
            "{indent}  <joint name=\"{}\" axis=\"0 0 1\" ref=\"{}\" range=\"{} {}\" armature=\"{}\" damping=\"0.5\" actuatorgravcomp=\"true\"/>",
            names::ARM_JOINTS[i],
            f(ur3e::HOME[i]),
            f(lo),
            f(hi),
            f(ARMATURE[i])
        );
        let _ = writeln!(
            x,
            "{indent}  <inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{}\"/>",
            v3(com),
            f(ur3e::LINK_MASS[i]),
            full_inertia(&inertia)
        );
        // Link capsule from this joint's origin to the next DH frame's origin; the first one
        // starts above the base casing.
        let start = if i == 0 { DVec3::new(0.0, 0.0, 0.09) } else { DVec3::ZERO };
        if (end - start).length() > 1e-6 {
            let _ = writeln!(
                x,
                "{indent}  <geom name=\"link_{}_capsule\" type=\"capsule\" fromto=\"{} {}\" size=\"{}\"/>",
                i + 1,
                v3(start),
                v3(end),
                f(LINK_RADIUS[i])
            );
        }
        indent.push_str("  ");
    }
    // The gripper on the flange (DH frame 6 = link_6 followed by its fixed part).
    let flange = ur3e::dh_fixed(5) * g::FLANGE_FROM_GRIPPER;
    let _ = writeln!(x, "{indent}<frame {}>", pose_attrs(&flange));
    write_gripper(x, &format!("{indent}  "), false);
    let _ = writeln!(x, "{indent}</frame>");
    for _ in 0..6 {
        indent.truncate(indent.len() - 2);
        let _ = writeln!(x, "{indent}</body>");
    }
    let _ = writeln!(x, "    </body>");
}
