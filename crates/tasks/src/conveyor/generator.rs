//! The parcel generator: size, mass and grip distributions from configuration.
//!
//! Built-in distributions:
//! - `sorting-seed001`: seed 001 §3.1, "the size of the considered parcels ranges between 5 cm
//!   to 45 cm (considering the maximum length of the parcel), with a weight between 0.05 kg and
//!   2 kg". The paper gives ranges only; we draw the long side uniformly in [0.05, 0.45] m, the
//!   short side uniformly in [0.05 m, long side], the mass uniformly in [0.05, 2] kg, and put
//!   the long side along the travel direction with probability 0.5 (our choices).
//! - `singulation-table`: the parcel-type table of the singulation paper's public code
//!   (reference/singulation-original-setup.md), sizes in code units of 5 mm (1:5 model in mm),
//!   the code's +1 unit per side, drawn with the table's empirical probabilities (the code
//!   trained with uniform types: `uniform_types = true`). Mass = density · l · w.
//! - `envelopes`: thin, light, small items for the out-of-distribution test of seed 001 §5.2
//!   ("envelopes are lighter and smaller; they interact less with the AMS surface"). Our
//!   choice: long side U[0.15, 0.35] m, short side U[0.10, long], mass U[0.01, 0.10] kg,
//!   surface friction 0.25 (boxes: 0.5).

use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

use super::parcel::ParcelKind;
use crate::error::TaskError;

/// One row of a size table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableEntry {
    /// Size along the travel direction, metres.
    pub length_m: f32,
    /// Size across the travel direction, metres.
    pub width_m: f32,
    /// Relative frequency (any positive scale).
    pub weight: f32,
}

/// A size/mass distribution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SizeDistribution {
    /// A built-in distribution by name: `sorting-seed001`, `singulation-table`, `envelopes`.
    Preset {
        /// Preset name.
        name: String,
    },
    /// Long side, short side and mass drawn uniformly.
    Uniform {
        /// [min, max] of the long side, metres.
        long_side_m: [f32; 2],
        /// [min, max] of the short side, metres (capped at the long side drawn).
        short_side_m: [f32; 2],
        /// [min, max] of the mass, kilograms.
        mass_kg: [f32; 2],
        /// Probability that the long side lies along the travel direction.
        #[serde(default = "half")]
        long_side_along_travel: f32,
        /// Surface friction coefficient.
        #[serde(default = "box_friction")]
        friction: f32,
        /// Box or envelope.
        #[serde(default = "box_kind")]
        item: ParcelKind,
    },
    /// A table of parcel types.
    Table {
        /// The types.
        types: Vec<TableEntry>,
        /// Mass per footprint area, kg/m².
        density_kg_per_m2: f32,
        /// Added to each side, metres (the singulation code adds 1 unit).
        #[serde(default)]
        pad_m: f32,
        /// Draw types uniformly instead of by weight.
        #[serde(default)]
        uniform_types: bool,
        /// Surface friction coefficient.
        #[serde(default = "box_friction")]
        friction: f32,
    },
    /// A weighted mixture (e.g. parcels with envelopes, seed 001 §5.2's mixed flow).
    Mixture {
        /// The components.
        components: Vec<MixtureComponent>,
    },
}

/// One component of a [`SizeDistribution::Mixture`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MixtureComponent {
    /// Relative frequency.
    pub weight: f32,
    /// The distribution.
    pub distribution: SizeDistribution,
}

fn half() -> f32 {
    0.5
}
fn box_friction() -> f32 {
    0.5
}
fn box_kind() -> ParcelKind {
    ParcelKind::Box
}

/// One drawn parcel, before it is placed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParcelDraw {
    /// Size along the travel direction, metres.
    pub length_m: f32,
    /// Size across the travel direction, metres.
    pub width_m: f32,
    /// Mass, kilograms.
    pub mass_kg: f32,
    /// Surface friction coefficient.
    pub friction: f32,
    /// Box or envelope.
    pub kind: ParcelKind,
}

/// Code units of the singulation paper's simulator, metres (a 1:5 model in millimetres).
pub const SINGULATION_UNIT_M: f32 = 0.005;

impl SizeDistribution {
    /// Seed 001 §3.1: 5–45 cm, 0.05–2 kg.
    pub fn sorting_seed001() -> Self {
        Self::Uniform {
            long_side_m: [0.05, 0.45],
            short_side_m: [0.05, 0.45],
            mass_kg: [0.05, 2.0],
            long_side_along_travel: 0.5,
            friction: 0.5,
            item: ParcelKind::Box,
        }
    }

    /// The singulation code's parcel table (l along travel × w across, code units), with its
    /// empirical probabilities in percent.
    pub fn singulation_table() -> Self {
        const TABLE: [(f32, f32, f32); 15] = [
            (40.0, 30.0, 0.92),
            (40.0, 40.0, 2.7),
            (60.0, 40.0, 3.6),
            (60.0, 50.0, 3.6),
            (80.0, 60.0, 14.41),
            (80.0, 60.0, 36.04),
            (120.0, 80.0, 9.01),
            (140.0, 80.0, 7.21),
            (82.0, 56.0, 2.7),
            (94.0, 76.0, 4.5),
            (220.0, 200.0, 9.01),
            (100.0, 100.0, 3.6),
            (168.0, 188.0, 1.8),
            (30.0, 30.0, 0.36),
            (200.0, 140.0, 0.54),
        ];
        Self::Table {
            types: TABLE
                .iter()
                .map(|&(l, w, p)| TableEntry {
                    length_m: (l as f64 * 0.005) as f32,
                    width_m: (w as f64 * 0.005) as f32,
                    weight: p,
                })
                .collect(),
            // Our choice: 10 kg/m² gives 1.2 kg for the common 0.4 m × 0.3 m parcel.
            density_kg_per_m2: 10.0,
            pad_m: SINGULATION_UNIT_M,
            uniform_types: false,
            friction: 0.5,
        }
    }

    /// Thin, light, small items (seed 001 §5.2).
    pub fn envelopes() -> Self {
        Self::Uniform {
            long_side_m: [0.15, 0.35],
            short_side_m: [0.10, 0.25],
            mass_kg: [0.01, 0.10],
            long_side_along_travel: 0.5,
            friction: 0.25,
            item: ParcelKind::Envelope,
        }
    }

    /// Resolves presets and checks every range; `key` is the TOML path for messages.
    pub fn resolve(&self, key: &str) -> Result<Self, TaskError> {
        let range = |k: &str, r: [f32; 2], min: f32| -> Result<(), TaskError> {
            if !(r[0].is_finite() && r[1].is_finite()) || r[0] < min || r[1] < r[0] {
                return Err(TaskError::scenario(
                    format!("{key}.{k}"),
                    format!("need {min} <= min <= max, got [{}, {}]", r[0], r[1]),
                ));
            }
            Ok(())
        };
        match self {
            Self::Preset { name } => match name.as_str() {
                "sorting-seed001" => Ok(Self::sorting_seed001()),
                "singulation-table" => Ok(Self::singulation_table()),
                "envelopes" => Ok(Self::envelopes()),
                other => Err(TaskError::UnknownName {
                    field: format!("{key}.name"),
                    value: other.into(),
                    expected: "sorting-seed001, singulation-table, envelopes".into(),
                }),
            },
            Self::Uniform {
                long_side_m,
                short_side_m,
                mass_kg,
                long_side_along_travel,
                friction,
                ..
            } => {
                range("long_side_m", *long_side_m, 1e-3)?;
                range("short_side_m", *short_side_m, 1e-3)?;
                range("mass_kg", *mass_kg, 1e-6)?;
                if short_side_m[0] > long_side_m[1] {
                    return Err(TaskError::scenario(
                        format!("{key}.short_side_m"),
                        "minimum exceeds the longest long side",
                    ));
                }
                if !(0.0..=1.0).contains(long_side_along_travel) {
                    return Err(TaskError::scenario(
                        format!("{key}.long_side_along_travel"),
                        "must be a probability in [0, 1]",
                    ));
                }
                check_friction(&format!("{key}.friction"), *friction)?;
                Ok(self.clone())
            }
            Self::Table {
                types,
                density_kg_per_m2,
                pad_m,
                friction,
                ..
            } => {
                if types.is_empty() {
                    return Err(TaskError::scenario(format!("{key}.types"), "is empty"));
                }
                for (i, t) in types.iter().enumerate() {
                    let ok = t.length_m > 0.0 && t.width_m > 0.0 && t.weight > 0.0;
                    if !(ok && t.length_m.is_finite() && t.width_m.is_finite()) {
                        return Err(TaskError::scenario(
                            format!("{key}.types[{i}]"),
                            "length_m, width_m and weight must be positive",
                        ));
                    }
                }
                if density_kg_per_m2.is_nan() || *density_kg_per_m2 <= 0.0 {
                    return Err(TaskError::scenario(
                        format!("{key}.density_kg_per_m2"),
                        "must be positive",
                    ));
                }
                if pad_m.is_nan() || *pad_m < 0.0 {
                    return Err(TaskError::scenario(format!("{key}.pad_m"), "must be >= 0"));
                }
                check_friction(&format!("{key}.friction"), *friction)?;
                Ok(self.clone())
            }
            Self::Mixture { components } => {
                if components.is_empty() {
                    return Err(TaskError::scenario(format!("{key}.components"), "is empty"));
                }
                let resolved = components
                    .iter()
                    .enumerate()
                    .map(|(i, c)| {
                        if c.weight.is_nan() || c.weight <= 0.0 {
                            return Err(TaskError::scenario(
                                format!("{key}.components[{i}].weight"),
                                "must be positive",
                            ));
                        }
                        Ok(MixtureComponent {
                            weight: c.weight,
                            distribution: c
                                .distribution
                                .resolve(&format!("{key}.components[{i}].distribution"))?,
                        })
                    })
                    .collect::<Result<_, _>>()?;
                Ok(Self::Mixture {
                    components: resolved,
                })
            }
        }
    }

    /// Longest side any draw can have, metres (for placement and observation bounds).
    pub fn max_side_m(&self) -> f32 {
        match self {
            Self::Preset { .. } => self.resolve("").map(|d| d.max_side_m()).unwrap_or(0.0),
            Self::Uniform { long_side_m, .. } => long_side_m[1],
            Self::Table { types, pad_m, .. } => {
                types
                    .iter()
                    .map(|t| t.length_m.max(t.width_m))
                    .fold(0.0, f32::max)
                    + pad_m
            }
            Self::Mixture { components } => components
                .iter()
                .map(|c| c.distribution.max_side_m())
                .fold(0.0, f32::max),
        }
    }

    fn draw<R: RngCore + ?Sized>(&self, rng: &mut R) -> ParcelDraw {
        match self {
            Self::Preset { .. } => self
                .resolve("")
                .expect("presets are resolved when the scenario is loaded")
                .draw(rng),
            Self::Uniform {
                long_side_m,
                short_side_m,
                mass_kg,
                long_side_along_travel,
                friction,
                item,
            } => {
                let long = uniform(rng, long_side_m[0], long_side_m[1]);
                let short = uniform(rng, short_side_m[0], short_side_m[1].min(long));
                let along = rng.random::<f32>() < *long_side_along_travel;
                let (length_m, width_m) = if along { (long, short) } else { (short, long) };
                ParcelDraw {
                    length_m,
                    width_m,
                    mass_kg: uniform(rng, mass_kg[0], mass_kg[1]),
                    friction: *friction,
                    kind: *item,
                }
            }
            Self::Table {
                types,
                density_kg_per_m2,
                pad_m,
                uniform_types,
                friction,
            } => {
                let t = if *uniform_types {
                    &types[rng.random_range(0..types.len())]
                } else {
                    &types[pick_weighted(rng, types.iter().map(|t| t.weight))]
                };
                let (l, w) = (t.length_m + pad_m, t.width_m + pad_m);
                ParcelDraw {
                    length_m: l,
                    width_m: w,
                    mass_kg: density_kg_per_m2 * l * w,
                    friction: *friction,
                    kind: ParcelKind::Box,
                }
            }
            Self::Mixture { components } => {
                let i = pick_weighted(rng, components.iter().map(|c| c.weight));
                components[i].distribution.draw(rng)
            }
        }
    }
}

fn check_friction(key: &str, friction: f32) -> Result<(), TaskError> {
    if !(friction > 0.0 && friction <= 2.0) {
        return Err(TaskError::scenario(key, "must be in (0, 2]"));
    }
    Ok(())
}

#[inline]
fn uniform<R: RngCore + ?Sized>(rng: &mut R, lo: f32, hi: f32) -> f32 {
    if hi <= lo {
        lo
    } else {
        lo + (hi - lo) * rng.random::<f32>()
    }
}

fn pick_weighted<R: RngCore + ?Sized>(
    rng: &mut R,
    weights: impl Iterator<Item = f32> + Clone,
) -> usize {
    let total: f32 = weights.clone().sum();
    let mut u = rng.random::<f32>() * total;
    let mut last = 0;
    for (i, w) in weights.enumerate() {
        if u < w {
            return i;
        }
        u -= w;
        last = i;
    }
    last
}

/// Draws parcels from a [`SizeDistribution`]. Stateless apart from the distribution: the
/// randomness comes from the env's seeded generator, so one seed gives one stream.
#[derive(Debug, Clone, PartialEq)]
pub struct ParcelGenerator {
    distribution: SizeDistribution,
}

impl ParcelGenerator {
    /// A generator for a checked distribution (see [`SizeDistribution::resolve`]).
    pub fn new(distribution: &SizeDistribution, key: &str) -> Result<Self, TaskError> {
        Ok(Self {
            distribution: distribution.resolve(key)?,
        })
    }

    /// One parcel's size, mass and grip (generic, so the env's own generator is inlined; a
    /// `&mut dyn RngCore` works too).
    pub fn draw<R: RngCore + ?Sized>(&self, rng: &mut R) -> ParcelDraw {
        self.distribution.draw(rng)
    }

    /// The distribution drawn from.
    pub fn distribution(&self) -> &SizeDistribution {
        &self.distribution
    }

    /// Longest side any parcel can have, metres.
    pub fn max_side_m(&self) -> f32 {
        self.distribution.max_side_m()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn seed001_sizes_and_masses_stay_in_the_papers_ranges() {
        let g = ParcelGenerator::new(&SizeDistribution::sorting_seed001(), "generator").unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..10_000 {
            let d = g.draw(&mut rng);
            let long = d.length_m.max(d.width_m);
            assert!((0.05..=0.45).contains(&long), "{d:?}");
            assert!(d.length_m.min(d.width_m) >= 0.05);
            assert!((0.05..=2.0).contains(&d.mass_kg));
        }
    }

    #[test]
    fn table_frequencies_follow_the_weights() {
        let g = ParcelGenerator::new(&SizeDistribution::singulation_table(), "generator").unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let n = 40_000;
        // 80×60 units appears twice in the table: 14.41 % + 36.04 %.
        let target = (81.0 * SINGULATION_UNIT_M, 61.0 * SINGULATION_UNIT_M);
        let hits = (0..n)
            .filter(|_| {
                let d = g.draw(&mut rng);
                (d.length_m - target.0).abs() < 1e-6 && (d.width_m - target.1).abs() < 1e-6
            })
            .count();
        let share = hits as f32 / n as f32;
        let expected = (14.41 + 36.04) / 100.0;
        assert!(
            (share - expected).abs() < 0.01,
            "share {share} vs {expected}"
        );
    }

    #[test]
    fn bad_ranges_name_the_key() {
        let bad = SizeDistribution::Uniform {
            long_side_m: [0.5, 0.1],
            short_side_m: [0.05, 0.1],
            mass_kg: [0.1, 1.0],
            long_side_along_travel: 0.5,
            friction: 0.5,
            item: ParcelKind::Box,
        };
        let err = ParcelGenerator::new(&bad, "generator").unwrap_err();
        assert_eq!(err.field(), "generator.long_side_m");
        let unknown = SizeDistribution::Preset {
            name: "nope".into(),
        };
        let err = ParcelGenerator::new(&unknown, "generator").unwrap_err();
        assert_eq!(err.field(), "generator.name");
    }
}
