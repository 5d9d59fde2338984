//! OctoMap's occupancy model: log-odds updates in float32, clamped, with a threshold.

use super::MapError;

/// The probabilities that define a map, as OctoMap's parameters of the same names.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OccupancyParams {
    /// Probability of a cell given a hit (a ray ends in it).
    pub prob_hit: f64,
    /// Probability of a cell given a miss (a ray passes through it).
    pub prob_miss: f64,
    /// Lower clamp of a cell's probability.
    pub clamping_min: f64,
    /// Upper clamp of a cell's probability.
    pub clamping_max: f64,
    /// A cell at or above this probability is occupied.
    pub occupancy_threshold: f64,
}

impl Default for OccupancyParams {
    /// OctoMap's defaults.
    fn default() -> Self {
        Self {
            prob_hit: 0.7,
            prob_miss: 0.4,
            clamping_min: 0.1192,
            clamping_max: 0.971,
            occupancy_threshold: 0.5,
        }
    }
}

/// OctoMap's `logodds`: computed in double, stored as float.
pub fn log_odds(probability: f64) -> f32 {
    (probability / (1.0 - probability)).ln() as f32
}

/// The occupancy parameters in log-odds, as the tree uses them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OccupancyModel {
    /// The probabilities the model was made from.
    pub params: OccupancyParams,
    /// Added to a cell's log-odds for a hit (> 0 unless `prob_hit` is 0.5).
    pub hit: f32,
    /// Added to a cell's log-odds for a miss (< 0 unless `prob_miss` is 0.5).
    pub miss: f32,
    /// Updates clamp a cell's log-odds to at least this.
    pub clamp_min: f32,
    /// Updates clamp a cell's log-odds to at most this.
    pub clamp_max: f32,
    /// A cell at or above this log-odds is occupied.
    pub threshold: f32,
}

impl OccupancyModel {
    /// Checks the parameters (probabilities strictly between 0 and 1, a hit raising occupancy
    /// and a miss lowering it, the clamps in order) and converts them to log-odds.
    pub fn new(params: OccupancyParams) -> Result<Self, MapError> {
        let open = |name: &str, p: f64| {
            if p > 0.0 && p < 1.0 {
                Ok(())
            } else {
                Err(MapError::Parameter(format!(
                    "{name} must be a probability strictly between 0 and 1, got {p}"
                )))
            }
        };
        open("prob_hit", params.prob_hit)?;
        open("prob_miss", params.prob_miss)?;
        open("clamping_min", params.clamping_min)?;
        open("clamping_max", params.clamping_max)?;
        open("occupancy_threshold", params.occupancy_threshold)?;
        if params.prob_hit < 0.5 {
            return Err(MapError::Parameter(format!(
                "prob_hit must be at least 0.5 (a hit raises occupancy), got {}",
                params.prob_hit
            )));
        }
        if params.prob_miss > 0.5 {
            return Err(MapError::Parameter(format!(
                "prob_miss must be at most 0.5 (a miss lowers occupancy), got {}",
                params.prob_miss
            )));
        }
        if params.clamping_min > params.clamping_max {
            return Err(MapError::Parameter(format!(
                "clamping_min ({}) must not exceed clamping_max ({})",
                params.clamping_min, params.clamping_max
            )));
        }
        Ok(Self {
            params,
            hit: log_odds(params.prob_hit),
            miss: log_odds(params.prob_miss),
            clamp_min: log_odds(params.clamping_min),
            clamp_max: log_odds(params.clamping_max),
            threshold: log_odds(params.occupancy_threshold),
        })
    }

    /// Whether a value in log-odds is at or above the threshold.
    pub fn is_occupied(&self, log_odds: f32) -> bool {
        log_odds >= self.threshold
    }

    /// Whether OctoMap's `updateNode` skips an update of an existing cell: it is already at the
    /// clamp the update pushes towards.
    pub fn aborts(&self, value: f32, delta: f32) -> bool {
        (delta >= 0.0 && value >= self.clamp_max) || (delta <= 0.0 && value <= self.clamp_min)
    }

    /// OctoMap's `updateNodeLogOdds`: add in float, then clamp.
    pub fn add(&self, value: f32, delta: f32) -> f32 {
        let sum = value + delta;
        if sum < self.clamp_min {
            self.clamp_min
        } else if sum > self.clamp_max {
            self.clamp_max
        } else {
            sum
        }
    }

    /// One update of an existing cell, as OctoMap's `updateNode`: skipped at the clamp, else
    /// added and clamped.
    pub fn update(&self, value: f32, delta: f32) -> f32 {
        if self.aborts(value, delta) {
            value
        } else {
            self.add(value, delta)
        }
    }

    /// `count` successive updates of an existing cell.
    pub fn repeat(&self, mut value: f32, delta: f32, count: u32) -> f32 {
        for _ in 0..count {
            if self.aborts(value, delta) {
                break;
            }
            value = self.add(value, delta);
        }
        value
    }

    /// `hits` successive hits of an existing cell.
    pub fn hits(&self, value: f32, hits: u32) -> f32 {
        self.repeat(value, self.hit, hits)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_octomaps() {
        let m = OccupancyModel::new(OccupancyParams::default()).unwrap();
        assert!((m.hit - 0.847_297_9).abs() < 1e-6);
        assert!((m.miss + 0.405_465_1).abs() < 1e-6);
        assert!((m.clamp_min + 2.000_028).abs() < 1e-5);
        assert!((m.clamp_max - 3.511_031).abs() < 1e-5);
        assert_eq!(m.threshold, 0.0);
        assert_eq!(m.hits(-10.0, 20), m.clamp_max);
        assert_eq!(m.hits(0.0, 1), m.hit);
        assert_eq!(m.update(m.clamp_min, m.miss), m.clamp_min);
        // A value beyond the clamp (from a file) is left alone by an update towards it.
        assert_eq!(m.update(5.0, m.hit), 5.0);
    }

    #[test]
    fn bad_probabilities_are_refused() {
        for p in [
            OccupancyParams {
                prob_hit: 1.0,
                ..Default::default()
            },
            OccupancyParams {
                prob_miss: 0.6,
                ..Default::default()
            },
            OccupancyParams {
                clamping_min: 0.99,
                ..Default::default()
            },
            OccupancyParams {
                occupancy_threshold: f64::NAN,
                ..Default::default()
            },
        ] {
            assert!(OccupancyModel::new(p).is_err(), "{p:?}");
        }
    }
}
