//! Mamdani fuzzy inference configured from data: the region-of-interest labelling of seed 001
//! (Sec. III-B, Fig. 5): segment features in, one score per class out, every class whose score
//! reaches `S_low` reported as a label.
//!
//! The semantics are the paper's (min/max for AND/OR, min implication, max aggregation, a
//! bisection defuzzifier) with scikit-fuzzy 0.5's conventions, which the oracle
//! `oracles/fuzzy_oracle.json` was produced with and which this crate reproduces on its 50
//! vectors (`tests/oracle.rs`: largest error 1.1e-15, every rule cut within 1e-12): inputs
//! clipped to their universe, memberships read by linear interpolation of their samples, the
//! output universe upsampled where each term crosses its cut.
//!
//! Membership functions are sampled once at load; an evaluation reuses a [`Scratch`] and does
//! not allocate (`tests/no_alloc.rs`). One evaluation of the oracle's system takes 4.2 µs of
//! CPU time, 16.5 µs of wall time on the shared 2-core bench machine at a load of 15
//! (`cargo bench -p sightline-fuzzy --bench fuzzy`; scikit-fuzzy: 34.8 ms).
//!
//! Modules: [`membership`] (shapes and universes), [`defuzz`] (centroid, bisector, mean of
//! maximum), `engine` ([`Engine`], [`Scratch`]), `rule` (the expression language).
//!
//! # The rule file
//!
//! A system is one TOML document:
//!
//! ```toml
//! s_low = 0.4                     # labels: outputs scoring at least this
//! defuzzification = "bisector"    # or "centroid", "mean_of_maximum"; bisector if absent
//!
//! [[input]]                       # inputs in the order `evaluate` takes them
//! name = "position"
//! min = 0.0
//! max = 1.0
//! points = 1001                   # samples from min to max inclusive; or `step = 0.001`
//!
//! [[input.term]]
//! name = "Edge"                   # one of: triangle = [a, b, c], trapezoid = [a, b, c, d],
//! union = [{ trapezoid = [0.0, 0.0, 0.15, 0.35] }, { trapezoid = [0.65, 0.85, 1.0, 1.0] }]
//!                                 # gaussian = { mean = m, sigma = s }, union = [shapes]
//! [[output]]                      # outputs in the order of the scores
//! name = "lock"
//! min = 0.0
//! max = 1.0
//! points = 1001
//!
//! [[output.term]]
//! name = "High"
//! trapezoid = [0.6, 0.8, 1.0, 1.0]
//!
//! [[rule]]
//! if = "position is Edge and not (size is Large or size is Medium)"
//! then = "lock is High"
//! ```
//!
//! A condition combines `variable is Term` and `variable is not Term` with `not`, `and`, `or`
//! and parentheses (`not` binds tightest, then `and`, then `or`); a consequent is one
//! `output is Term`. Every mistake is a [`ConfigError`] naming the variable, term or rule
//! (1-based): unknown names, empty or unevenly stepped universes, NaN or infinite numbers,
//! unordered triangle or trapezoid points, non-positive sigmas, terms that are zero on their
//! whole universe, outputs no rule concludes on. NaN inputs are an [`EvalError`].
//!
//! ```
//! let engine = sightline_fuzzy::door_rules()?;
//! let mut scratch = engine.scratch();
//! // position, height (m), shape regularity, size (m): a lock cover below the handle.
//! let scores = engine.evaluate(&[0.14, 0.95, 0.95, 0.089], &mut scratch)?;
//! let labels: Vec<_> = engine.labels(scores).map(|l| l.class).collect();
//! assert_eq!(labels, ["lock"]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # The door rule file
//!
//! [`door_rules`] is `rules/door.toml`. The paper's Fig. 5 names the terms but gives no numbers,
//! so the file was derived as follows, without tuning on any simulator seed (every door seed is
//! therefore held out for the application's evaluation):
//!
//! * **Structure and outputs from the oracle system**: the same four inputs, terms, and twelve
//!   rules (a strong rule per class, a weaker variant, and `not (strong) -> Low` so every output
//!   can always be defuzzified), outputs Low/Medium/High evenly spread on [0, 1].
//! * **position** is the distance of the segment's centre from the nearer vertical edge of the
//!   leaf divided by half the leaf's width (0 on an edge, 1 on the centre line), because the
//!   head scan finds both frame lines but not which side the hinges are on. The oracle's
//!   position runs across the whole leaf with Edge at both ends; folding it gives Edge =
//!   trapezoid (0, 0, 0.3, 0.7) and Center = (0.5, 0.8, 1, 1), the same distances from the
//!   edge. Handles and lock covers sit at the backset from the latch edge (55–65 mm,
//!   DIN 18251-1 mortice locks; a 120–140 mm lever on a 50 mm rosette puts the handle's centre
//!   about 0.11 m in): 0.15–0.3
//!   on a 0.76–1.0 m leaf, fully Edge. A switch beside the frame lies outside the leaf, clipped
//!   to 0, Edge (the paper's inside/outside filter then separates it from handles and locks).
//! * **height** (metres above the floor): lever handles at 1.05 m (DIN 18101) within the
//!   0.865–1.22 m allowed for operable door hardware (ADA 2010 Standards §404.2.7); the keyhole
//!   70–72 mm below the handle's spindle (DIN 18251-1 "Entfernung"), so lock covers at
//!   0.78–1.03 m; switches at 1.05 m (DIN 18015-3 installation zones); door plates and signs at
//!   1.22–1.525 m (ADA §703.4.1) to about 1.7 m. Center = (0.6, 0.75, 1.2, 1.35) is full over
//!   locks, handles and switches; High = (1.2, 1.4, 1.7, 1.85) over plates; VeryHigh from 1.7 m
//!   towards the leaf's top (1.985 m standard leaves, DIN 18101); VeryLow and Low as the
//!   oracle's.
//! * **shape** `max(A_S/A_R, A_S/A_C)`: rectangles and ellipses (covers, plates, switch plates)
//!   score near 1, Perfect = (0.8, 0.92, 1, 1); a lever on its rosette fills about half its
//!   rectangle (0.35–0.5), so Irregular is widened to (0.2, 0.35, 0.5, 0.65) and Regular moved
//!   to (0.55, 0.72, 0.9); Linear as the oracle's.
//! * **size** (diameter of the circumscribed circle, metres): lock covers and escutcheons are
//!   40–55 mm round up to 40 × 80 mm (89 mm across, the simulated cover's), Small =
//!   (0.03, 0.045, 0.09, 0.105); switch plates are 80–86 mm squares (113–122 mm across), levers
//!   on rosettes 150–165 mm, small door plates 150 × 50 mm (158 mm), Medium =
//!   (0.095, 0.115, 0.2, 0.26); VerySmall below 40 mm, Large from 0.2 m.
//! * **One rule changed from the oracle's**: its switch rule asks for a Small part, the same
//!   size as a lock, and at the same height a lock and a switch then tie (oracle vector 0: both
//!   0.258). Switch plates are larger than lock covers, so the door file's switch rules ask for
//!   Medium and for Edge.
//! * `s_low = 0.4`, the threshold of the paper's Fig. 6.
//!
//! `tests/door.rs` checks that a typical handle, lock, plate and switch get their own label.

pub mod defuzz;
mod engine;
mod error;
pub mod membership;
mod rule;

pub use defuzz::Defuzzification;
pub use engine::{Engine, Label, RuleSpec, Scratch, SystemSpec, TermSpec, VariableSpec};
pub use error::{ConfigError, EvalError, Role};
pub use membership::{MAX_SAMPLES, Shape, Universe};

/// The door rule file (see the crate documentation for how its numbers were chosen).
pub const DOOR_RULES: &str = include_str!("../rules/door.toml");

/// The engine of [`DOOR_RULES`]; inputs `position`, `height`, `shape`, `size`, outputs
/// `handle`, `lock`, `plate`, `switch`.
pub fn door_rules() -> Result<Engine, ConfigError> {
    Engine::from_toml(DOOR_RULES)
}
