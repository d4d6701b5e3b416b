//! The adaptive choice among neighbourhood generators (adaptive large neighbourhood
//! search, ALNS, as MAPF-LNS uses it: Li et al. 2021, section 4.3): a roulette wheel
//! over one weight per generator, each weight moved towards the SOC its groups remove.

use crate::neighbours::Generator;
use mapf_core::GeneratorFigures;
use mapf_core::generate::below;
use rand_chacha::ChaCha8Rng;

/// A generator's weight never falls below this share of the largest, so that one whose
/// groups stopped paying for a while is still tried now and then and can come back.
const FLOOR: f64 = 0.02;

/// ALNS weights: generator `i` is picked with probability `weights[i] / sum`, and after
/// each of its groups `weights[i] = r * gain + (1 - r) * weights[i]`, with `r` the
/// reaction factor and `gain` the SOC the group removed (0 if it was not kept).
#[derive(Clone, Debug)]
pub(crate) struct Roulette {
    weights: Vec<f64>,
    reaction: f64,
}

impl Roulette {
    /// `arms` generators, all of weight 1.
    pub(crate) fn new(arms: usize, reaction: f64) -> Roulette {
        Roulette { weights: vec![1.0; arms], reaction }
    }

    #[cfg(test)]
    pub(crate) fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// A generator, by the roulette.
    pub(crate) fn pick(&self, rng: &mut ChaCha8Rng) -> usize {
        let sum: f64 = self.weights.iter().sum();
        // 2^32 steps of the wheel: ample for a few weights, and exact in an f64.
        const STEPS: usize = 1 << 32;
        let mut x = below(rng, STEPS) as f64 / STEPS as f64 * sum;
        for (i, &w) in self.weights.iter().enumerate() {
            if x < w {
                return i;
            }
            x -= w;
        }
        self.weights.len() - 1
    }

    /// Moves generator `arm`'s weight towards `gain`.
    pub(crate) fn reward(&mut self, arm: usize, gain: f64) {
        let r = self.reaction;
        self.weights[arm] = r * gain + (1.0 - r) * self.weights[arm];
        let floor = FLOOR * self.weights.iter().copied().fold(0.0, f64::max);
        for w in &mut self.weights {
            *w = w.max(floor);
        }
    }
}

/// The adaptive choice among every [`Generator`]: the roulette, and each generator's
/// figures for the stats.
#[derive(Clone, Debug)]
pub(crate) struct Choice {
    wheel: Roulette,
    figures: Vec<GeneratorFigures>,
}

impl Choice {
    pub(crate) fn new(reaction: f64) -> Choice {
        let figures = Generator::ALL
            .iter()
            .map(|g| GeneratorFigures { name: g.name().to_string(), ..GeneratorFigures::default() })
            .collect();
        Choice { wheel: Roulette::new(Generator::ALL.len(), reaction), figures }
    }

    /// The generator of the next group, as its index in [`Generator::ALL`].
    pub(crate) fn pick(&self, rng: &mut ChaCha8Rng) -> usize {
        self.wheel.pick(rng)
    }

    /// What became of a group of `size` agents made by generator `arm`: `gain` steps
    /// of SOC removed (0 if it was not kept). The weight moves towards the gain per
    /// agent replanned, as a large group costs more than a small one.
    pub(crate) fn settle(&mut self, arm: usize, size: usize, kept: bool, gain: u64) {
        self.wheel.reward(arm, gain as f64 / size.max(1) as f64);
        let f = &mut self.figures[arm];
        f.tried += 1;
        f.kept += u64::from(kept);
        f.gain += gain;
    }

    pub(crate) fn figures(self) -> Vec<GeneratorFigures> {
        self.figures
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;

    #[test]
    fn the_weights_move_towards_the_generator_that_yields() {
        // Three generators; only the second ever removes anything (2 steps a group).
        let mut wheel = Roulette::new(3, 0.05);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut picks = [0u32; 3];
        let mut late = [0u32; 3];
        for round in 0..2000 {
            let arm = wheel.pick(&mut rng);
            picks[arm] += 1;
            if round >= 1000 {
                late[arm] += 1;
            }
            wheel.reward(arm, if arm == 1 { 2.0 } else { 0.0 });
        }
        let w = wheel.weights();
        assert!(w[1] > 10.0 * w[0] && w[1] > 10.0 * w[2], "weights {w:?}");
        assert!(w[0] > 0.0 && w[2] > 0.0, "a floor keeps every generator in play: {w:?}");
        assert!(late[1] > 9 * (late[0] + late[2]), "later picks {late:?} (all {picks:?})");
        assert!(late[0] + late[2] > 0, "the others are still tried: {late:?}");
    }

    #[test]
    fn a_later_yield_wins_the_weight_back() {
        let mut wheel = Roulette::new(2, 0.1);
        for _ in 0..200 {
            wheel.reward(0, 3.0);
            wheel.reward(1, 0.0);
        }
        assert!(wheel.weights()[0] > wheel.weights()[1]);
        for _ in 0..200 {
            wheel.reward(0, 0.0);
            wheel.reward(1, 3.0);
        }
        assert!(wheel.weights()[1] > 10.0 * wheel.weights()[0], "{:?}", wheel.weights());
    }

    #[test]
    fn equal_weights_pick_evenly() {
        let wheel = Roulette::new(4, 0.1);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut picks = [0u32; 4];
        for _ in 0..4000 {
            picks[wheel.pick(&mut rng)] += 1;
        }
        assert!(picks.iter().all(|&n| (850..1150).contains(&n)), "{picks:?}");
    }

    #[test]
    fn the_choice_weighs_the_gain_per_agent_and_counts_the_groups() {
        let mut choice = Choice::new(0.1);
        // Generator 1 removes 8 steps with groups of 8, generator 2 removes 2 with groups
        // of 1: per agent replanned, the second yields more.
        for _ in 0..100 {
            choice.settle(1, 8, true, 8);
            choice.settle(2, 1, true, 2);
            choice.settle(3, 4, false, 0);
        }
        let w = choice.wheel.weights();
        assert!(w[2] > 1.9 * w[1] && w[1] > 10.0 * w[3], "{w:?}");
        let f = choice.figures();
        assert_eq!(f.len(), Generator::ALL.len());
        assert_eq!((f[1].tried, f[1].kept, f[1].gain), (100, 100, 800));
        assert_eq!((f[3].tried, f[3].kept, f[3].gain), (100, 0, 0));
        assert_eq!(f[2].name, Generator::ALL[2].name());
    }
}
