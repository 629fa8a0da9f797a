//! Parameter ranges of the glassware families, their validation, and drawing one piece of
//! glassware from them.
use crate::error::{Result, SceneError};
use crate::glassware::{CylindricalCup, Glassware, Mug, PrismaticCup, WineGlass};
use crate::rng::Stream;
use serde::{Deserialize, Serialize};

/// A closed range `[lo, hi]` of a parameter.
pub type Range = [f32; 2];

/// Parameter ranges of the cylindrical cup family (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CylindricalCupRanges {
    /// Outer base radius.
    pub radius_bottom: Range,
    /// Extra radius at the rim over the base (taper; 0 = straight).
    pub taper: Range,
    /// Height.
    pub height: Range,
    /// Wall thickness.
    pub wall: Range,
    /// Base thickness.
    pub base: Range,
}
impl Default for CylindricalCupRanges {
    fn default() -> Self {
        Self {
            radius_bottom: [0.028, 0.038],
            taper: [0.0, 0.008],
            height: [0.085, 0.12],
            wall: [0.0022, 0.0035],
            base: [0.006, 0.012],
        }
    }
}

/// Parameter ranges of the prismatic cup family (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PrismaticCupRanges {
    /// Side counts to choose from.
    pub sides: Vec<u32>,
    /// Outer base circumradius.
    pub radius_bottom: Range,
    /// Extra circumradius at the rim (taper).
    pub taper: Range,
    /// Height.
    pub height: Range,
    /// Wall thickness.
    pub wall: Range,
    /// Base thickness.
    pub base: Range,
}
impl Default for PrismaticCupRanges {
    fn default() -> Self {
        Self {
            sides: vec![6, 8],
            radius_bottom: [0.03, 0.04],
            taper: [0.0, 0.006],
            height: [0.08, 0.11],
            wall: [0.0025, 0.0035],
            base: [0.007, 0.012],
        }
    }
}

/// Parameter ranges of the mug family (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MugRanges {
    /// Body radius.
    pub radius: Range,
    /// Body height.
    pub height: Range,
    /// Wall thickness.
    pub wall: Range,
    /// Base thickness.
    pub base: Range,
    /// Handle reach beyond the wall.
    pub handle_reach: Range,
    /// Handle span as a fraction of the body height.
    pub handle_span_fraction: Range,
    /// Handle tube radius.
    pub handle_radius: Range,
}
impl Default for MugRanges {
    fn default() -> Self {
        Self {
            radius: [0.036, 0.044],
            height: [0.085, 0.105],
            wall: [0.0035, 0.005],
            base: [0.006, 0.01],
            handle_reach: [0.02, 0.03],
            handle_span_fraction: [0.5, 0.65],
            handle_radius: [0.0045, 0.006],
        }
    }
}

/// Parameter ranges of the wine glass family (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WineGlassRanges {
    /// Foot radius.
    pub foot_radius: Range,
    /// Foot thickness.
    pub foot_thickness: Range,
    /// Stem radius.
    pub stem_radius: Range,
    /// Stem height.
    pub stem_height: Range,
    /// Bowl radius.
    pub bowl_radius: Range,
    /// Bowl height.
    pub bowl_height: Range,
    /// Bowl wall.
    pub wall: Range,
}
impl Default for WineGlassRanges {
    fn default() -> Self {
        Self {
            foot_radius: [0.03, 0.038],
            foot_thickness: [0.003, 0.005],
            stem_radius: [0.0035, 0.005],
            stem_height: [0.05, 0.075],
            bowl_radius: [0.036, 0.044],
            bowl_height: [0.075, 0.095],
            wall: [0.0015, 0.0025],
        }
    }
}

/// Ranges of all glassware families; parameters are drawn uniformly from them.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FamilyRanges {
    /// Cylindrical cups.
    pub cylindrical_cup: CylindricalCupRanges,
    /// Prismatic cups.
    pub prismatic_cup: PrismaticCupRanges,
    /// Mugs.
    pub mug: MugRanges,
    /// Wine glasses.
    pub wine_glass: WineGlassRanges,
}

/// Glass families a spec may name.
pub const GLASS_FAMILIES: [&str; 4] = ["cylindrical_cup", "prismatic_cup", "mug", "wine_glass"];

fn check_ranges(prefix: &str, named: &[(&str, Range)]) -> Result<()> {
    for (name, [lo, hi]) in named {
        if !(lo.is_finite() && hi.is_finite() && *lo >= 0.0 && lo <= hi) {
            return Err(SceneError::invalid(
                format!("{prefix}.{name}"),
                format!("[{lo}, {hi}]"),
                "must be finite with 0 ≤ lo ≤ hi",
            ));
        }
    }
    Ok(())
}

impl FamilyRanges {
    /// Checks that every range is well formed.
    pub fn validate(&self) -> Result<()> {
        let c = &self.cylindrical_cup;
        check_ranges(
            "ranges.cylindrical_cup",
            &[("radius_bottom", c.radius_bottom), ("taper", c.taper), ("height", c.height), ("wall", c.wall), ("base", c.base)],
        )?;
        let p = &self.prismatic_cup;
        check_ranges(
            "ranges.prismatic_cup",
            &[("radius_bottom", p.radius_bottom), ("taper", p.taper), ("height", p.height), ("wall", p.wall), ("base", p.base)],
        )?;
        if p.sides.is_empty() || p.sides.iter().any(|s| !(5..=12).contains(s)) {
            return Err(SceneError::invalid(
                "ranges.prismatic_cup.sides",
                format!("{:?}", p.sides),
                "must be a non-empty list of values within [5, 12]",
            ));
        }
        let m = &self.mug;
        check_ranges(
            "ranges.mug",
            &[
                ("radius", m.radius),
                ("height", m.height),
                ("wall", m.wall),
                ("base", m.base),
                ("handle_reach", m.handle_reach),
                ("handle_span_fraction", m.handle_span_fraction),
                ("handle_radius", m.handle_radius),
            ],
        )?;
        let w = &self.wine_glass;
        check_ranges(
            "ranges.wine_glass",
            &[
                ("foot_radius", w.foot_radius),
                ("foot_thickness", w.foot_thickness),
                ("stem_radius", w.stem_radius),
                ("stem_height", w.stem_height),
                ("bowl_radius", w.bowl_radius),
                ("bowl_height", w.bowl_height),
                ("wall", w.wall),
            ],
        )
    }

    /// Draws one piece of glassware of `family` from the ranges with `seed`.
    pub fn sample(&self, family: &str, seed: u64) -> Result<Glassware> {
        let mut rng = Stream::new(seed, family);
        let mut draw = |r: Range| rng.range(r[0] as f64, r[1] as f64) as f32;
        let g = match family {
            "cylindrical_cup" => {
                let c = &self.cylindrical_cup;
                let rb = draw(c.radius_bottom);
                Glassware::CylindricalCup(CylindricalCup {
                    radius_bottom: rb,
                    radius_top: rb + draw(c.taper),
                    height: draw(c.height),
                    wall: draw(c.wall),
                    base: draw(c.base),
                })
            }
            "prismatic_cup" => {
                let p = &self.prismatic_cup;
                let sides = p.sides[(draw([0.0, 1.0]) * p.sides.len() as f32) as usize % p.sides.len()];
                let rb = draw(p.radius_bottom);
                Glassware::PrismaticCup(PrismaticCup {
                    sides,
                    radius_bottom: rb,
                    radius_top: rb + draw(p.taper),
                    height: draw(p.height),
                    wall: draw(p.wall),
                    base: draw(p.base),
                })
            }
            "mug" => {
                let m = &self.mug;
                let height = draw(m.height);
                Glassware::Mug(Mug {
                    radius: draw(m.radius),
                    height,
                    wall: draw(m.wall),
                    base: draw(m.base),
                    handle_reach: draw(m.handle_reach),
                    handle_span: draw(m.handle_span_fraction) * height,
                    handle_radius: draw(m.handle_radius),
                })
            }
            "wine_glass" => {
                let w = &self.wine_glass;
                Glassware::WineGlass(WineGlass {
                    foot_radius: draw(w.foot_radius),
                    foot_thickness: draw(w.foot_thickness),
                    stem_radius: draw(w.stem_radius),
                    stem_height: draw(w.stem_height),
                    bowl_radius: draw(w.bowl_radius),
                    bowl_height: draw(w.bowl_height),
                    wall: draw(w.wall),
                })
            }
            other => {
                return Err(SceneError::invalid(
                    "kind",
                    other,
                    format!("unknown glass family; expected one of {GLASS_FAMILIES:?}"),
                ));
            }
        };
        g.validate(family)?;
        Ok(g)
    }
}
