//! The model assumptions of a study, in words, for the report header.

use crate::mechanism::Mechanism;

/// Sentences stating what the numbers assume, for a study with the mechanism `mechanism`.
pub fn assumptions(mechanism: Option<&Mechanism>) -> Vec<String> {
    let mut v = vec![
        "Units: SI internally (m, N, rad); lengths are reported in mm, angles in deg unless a measure says otherwise.".to_string(),
        "Feature coordinates are assembly coordinates at nominal; tolerances deviate each feature's frame exactly (rotation vectors through Rodrigues' formula), not by a linearised stack.".to_string(),
        "Tolerance half-widths are +/-3 sigma for normal distributions unless a sigma level is given; position zones are diametral, sampled as independent x and y deviations, with MMC/LMC bonus from the sampled size.".to_string(),
        "Plane datums mate face to face; hole/pin and slot/pin floats are uniform within the sampled clearance; a feature passed from a tool takes the tool feature's frame.".to_string(),
        "Worst-case and RSS stacks are linearised from the HLM runs (each source at its low and high end, the others nominal); the Monte Carlo is exact.".to_string(),
        "Cp/Cpk use the pooled within-batch sigma (batches of 4096 samples as subgroups), Pp/Ppk the overall sigma; Monte Carlo samples are independent, so the two agree within sampling error.".to_string(),
        "Pretension (paper section 4): the roller diameter that always assembles is the 0.135 % quantile of slot width - 2 |roller-to-track misfit| with the rigid panel best-fitted on its rollers; pretension = roller minimum diameter - that diameter.".to_string(),
    ];
    if let Some(m) = mechanism {
        let s = m.spec();
        let l = s.stiffness.layout();
        let extras = if l.extras > 0 {
            format!(
                "; its {} DOF(s) with no role ({}) are free and condensed out once",
                l.extras,
                s.stiffness.names()[l.attached()..].join(", ")
            )
        } else {
            String::new()
        };
        v.push(format!(
            "Panel stiffness: the {}-DOF condensed matrix of the file (paper Table 1 method) on {} rollers and {} actuators{extras}, scaled by the stiffness scale; tracks rotate in their (v, w) plane (paper eq. 3), along-track roller DOFs are condensed out (eq. 5-6); every actuator moves by the same stroke.",
            l.dofs(),
            l.rollers,
            l.actuators
        ));
        if let crate::mechanism::TrackShape::Arc { radius_m } = s.track {
            v.push(format!(
                "Tracks: circular arcs of radius {:.0} mm about one common axis; the panel rotates with them and the stroke is the arc length at the rollers; a misaligned arc adds R sin(theta) sin(s/R) - s sin(theta) to the straight-track misfit (first order in the misalignment).",
                radius_m * 1e3
            ));
        }
        v.push(format!(
            "Contact: {} roller/track contact with the sampled clearance as a two-sided dead band; rolling friction coefficient {} applied in one explicit pass.",
            s.contact.name(),
            s.friction
        ));
        let shares = match &s.aero_weights {
            None => format!("in {} equal shares at the rollers", l.rollers),
            Some(w) => {
                let t: f64 = w.iter().sum();
                format!(
                    "shared by the rollers as {}",
                    w.iter()
                        .map(|x| format!("{:.3}", x / t))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            }
        };
        v.push(format!(
            "Aerodynamic load: {:.1} kN at full deflection ({:.1} deg), proportional to deflection, normal to the panel, {shares} (paper sections 3.3 and 5); deflection proportional to stroke.",
            s.aero_load_n / 1e3,
            s.deflection_full_rad.to_degrees()
        ));
        let l = &s.actuator_limits;
        v.push(match l.common() {
            Some(limit) => format!(
                "Jam: the largest |actuator force| over {} stroke steps to {:.0} mm exceeds the {:.2} kN limit per actuator; quasi-static, inertia neglected (paper section 3).",
                s.steps,
                s.stroke_m * 1e3,
                limit / 1e3
            ),
            None => format!(
                "Jam: an actuator's largest |force| over {} stroke steps to {:.0} mm exceeds its own limit, {}; the utilisation is the largest force-to-limit ratio (above 1: jammed); quasi-static, inertia neglected (paper section 3).",
                s.steps,
                s.stroke_m * 1e3,
                l.words()
            ),
        });
    }
    v
}
