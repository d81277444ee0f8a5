//! One colour and line style per method, shared by the app's plots and the
//! command line's SVG reports (pure data, no drawing here).
//!
//! Each algorithm has one hue; its variants differ by shade *and* line
//! style, so that a pair stays apart without colour vision: the variant that
//! uses all demonstrations (°) and TAW-DI are dark and solid, the one that
//! keeps only the optimal demonstrations (*) and the TAW-BC ablation are
//! light and dashed, DAgger is dotted. The shades are mid-tones that read
//! on the app's dark plots and on the reports' white ones.

use crate::Method;

/// How a method's line is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dash {
    Solid,
    Dashed,
    Dotted,
}

impl Dash {
    /// The SVG `stroke-dasharray` (`None` for a solid line), for a 2.5 px line.
    pub fn svg_dasharray(self) -> Option<&'static str> {
        match self {
            Dash::Solid => None,
            Dash::Dashed => Some("8 4"),
            Dash::Dotted => Some("2 3"),
        }
    }
}

/// A method's colour and line style.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MethodStyle {
    pub rgb: [u8; 3],
    /// The same colour as `#rrggbb`.
    pub hex: &'static str,
    pub dash: Dash,
}

const fn style(rgb: [u8; 3], hex: &'static str, dash: Dash) -> MethodStyle {
    MethodStyle { rgb, hex, dash }
}

/// The style of `method`.
pub fn of(method: Method) -> MethodStyle {
    match method {
        Method::TawDi => style([214, 39, 40], "#d62728", Dash::Solid),
        Method::TawBc => style([255, 152, 150], "#ff9896", Dash::Dashed),
        Method::DartAll => style([44, 123, 212], "#2c7bd4", Dash::Solid),
        Method::DartStar => style([150, 196, 236], "#96c4ec", Dash::Dashed),
        Method::BcAll => style([44, 160, 44], "#2ca02c", Dash::Solid),
        Method::BcStar => style([152, 223, 138], "#98df8a", Dash::Dashed),
        Method::Dagger => style([196, 150, 40], "#c49628", Dash::Dotted),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_matches_rgb_and_every_style_differs() {
        for m in Method::ALL {
            let s = of(m);
            assert_eq!(s.hex, format!("#{:02x}{:02x}{:02x}", s.rgb[0], s.rgb[1], s.rgb[2]), "{}", m.name());
        }
        for (i, a) in Method::ALL.iter().enumerate() {
            for b in &Method::ALL[i + 1..] {
                assert_ne!(of(*a).rgb, of(*b).rgb, "{} and {}", a.name(), b.name());
            }
        }
    }

    #[test]
    fn the_two_variants_of_an_algorithm_differ_by_line_style_and_shade() {
        let luma = |m: Method| {
            let [r, g, b] = of(m).rgb;
            0.299 * f64::from(r) + 0.587 * f64::from(g) + 0.114 * f64::from(b)
        };
        for (all, star) in
            [(Method::BcAll, Method::BcStar), (Method::DartAll, Method::DartStar), (Method::TawDi, Method::TawBc)]
        {
            assert_ne!(of(all).dash, of(star).dash, "{}", all.name());
            assert!(luma(star) - luma(all) > 40.0, "{} vs {}", all.name(), star.name());
        }
    }
}
