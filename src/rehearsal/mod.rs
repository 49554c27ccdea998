//! Rehearsing a mission before it flies (pure): the service's flight manager flies it in
//! virtual time against the emulated fleet, once per seed, under conditions drawn from a
//! conditions file ([`conditions`]); each flight is summed up in a record ([`flight`]), the
//! records in a report with a go/no-go ([`report`]). The same seed gives the same flight bit
//! for bit, so seeds can be flown on any number of threads, shards or machines, and merged.

pub mod conditions;
pub mod dist;
pub mod flight;
pub mod report;
pub mod vehicles;

pub use conditions::{Conditions, Drawn, Thresholds};
pub use flight::{FlightRecord, Outcome, Rehearsal, Snapshot};
pub use report::Report;

/// Why a rehearsal cannot be run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RehearsalError {
    /// A conditions file that is not valid TOML or has an unknown key.
    #[error("{0}")]
    Parse(String),
    /// A condition with an unusable value.
    #[error("conditions: {field} = {value}: {reason}")]
    Conditions {
        /// The field, e.g. `plant.motor_lag`.
        field: String,
        /// Its value.
        value: String,
        /// Why.
        reason: String,
    },
    /// The mission cannot be compiled.
    #[error("mission: {0}")]
    Mission(String),
    /// The service's configuration cannot fly missions.
    #[error("{0}")]
    Setup(String),
    /// A shard that is not `i/n` with i < n.
    #[error("--shard {0:?}: expected i/n with 0 <= i < n (e.g. 0/4)")]
    Shard(String),
}

/// A shard of a campaign: the seeds whose position in the campaign is `index` modulo
/// `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Which (0-based).
    pub index: u64,
    /// Of how many.
    pub count: u64,
}

impl Shard {
    /// The whole campaign.
    pub const ALL: Self = Self { index: 0, count: 1 };

    /// Parses `i/n`.
    pub fn parse(s: &str) -> Result<Self, RehearsalError> {
        let bad = || RehearsalError::Shard(s.to_string());
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (u64, u64) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// The seeds of a campaign of `seeds` flights from `first` that this shard flies.
    pub fn seeds(&self, first: u64, seeds: u64) -> Vec<u64> {
        (0..seeds).filter(|k| k % self.count == self.index).map(|k| first.wrapping_add(k)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_split_a_campaign_into_disjoint_parts_that_cover_it() {
        let shards: Vec<Shard> = (0..4).map(|i| Shard::parse(&format!("{i}/4")).unwrap()).collect();
        let mut all: Vec<u64> = shards.iter().flat_map(|s| s.seeds(1, 10)).collect();
        all.sort_unstable();
        assert_eq!(all, (1..=10).collect::<Vec<_>>());
        assert_eq!(shards[1].seeds(1, 10), vec![2, 6, 10]);
        assert_eq!(Shard::ALL.seeds(5, 3), vec![5, 6, 7]);
        for bad in ["4/4", "1", "a/2", "0/0", "-1/3"] {
            assert!(Shard::parse(bad).unwrap_err().to_string().contains(bad), "{bad}");
        }
    }
}
