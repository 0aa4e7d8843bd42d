//! Token accounting and what it costs: [`Usage`] sums, and a per-model [`PriceTable`].

use std::collections::BTreeMap;
use std::ops::{Add, AddAssign};

use serde::{Deserialize, Serialize};

/// Tokens one reply (or a sum of replies) used, as the server's `usage` reports them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Usage {
    /// Tokens of the request (text and images).
    pub prompt_tokens: u64,
    /// Tokens of the reply (reasoning tokens included, as OpenAI counts them).
    pub completion_tokens: u64,
}

impl Usage {
    /// Prompt plus completion tokens.
    pub fn total(&self) -> u64 {
        self.prompt_tokens + self.completion_tokens
    }
}

impl Add for Usage {
    type Output = Usage;

    fn add(self, other: Usage) -> Usage {
        Usage {
            prompt_tokens: self.prompt_tokens + other.prompt_tokens,
            completion_tokens: self.completion_tokens + other.completion_tokens,
        }
    }
}

impl AddAssign for Usage {
    fn add_assign(&mut self, other: Usage) {
        *self = *self + other;
    }
}

impl std::iter::Sum for Usage {
    fn sum<I: Iterator<Item = Usage>>(iter: I) -> Usage {
        iter.fold(Usage::default(), Add::add)
    }
}

/// A model's list price, in US dollars per million tokens.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModelPrice {
    /// USD per 1M prompt tokens.
    pub prompt_per_mtok: f64,
    /// USD per 1M completion tokens.
    pub completion_per_mtok: f64,
}

/// Prices per model. A model name matches its own entry or, failing that, the longest entry it
/// starts with, so a dated snapshot (`gpt-4o-2024-08-06`) is priced as its family (`gpt-4o`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PriceTable {
    prices: BTreeMap<String, ModelPrice>,
}

/// List prices (USD per 1M prompt and completion tokens) of a few common models, as published by
/// their vendors in 2025; override them with [`PriceTable::set`].
const DEFAULT_PRICES: &[(&str, f64, f64)] = &[
    ("gpt-4", 30.0, 60.0),
    ("gpt-4-turbo", 10.0, 30.0),
    ("gpt-4o", 2.5, 10.0),
    ("gpt-4o-mini", 0.15, 0.6),
    ("gpt-4.1", 2.0, 8.0),
    ("gpt-4.1-mini", 0.4, 1.6),
    ("gpt-4.1-nano", 0.1, 0.4),
    ("gpt-5", 1.25, 10.0),
    ("gpt-5-mini", 0.25, 2.0),
    ("gpt-5-nano", 0.05, 0.4),
    ("o3", 2.0, 8.0),
    ("o4-mini", 1.1, 4.4),
];

impl Default for PriceTable {
    fn default() -> Self {
        let prices = DEFAULT_PRICES
            .iter()
            .map(|&(m, p, c)| {
                (
                    m.to_string(),
                    ModelPrice {
                        prompt_per_mtok: p,
                        completion_per_mtok: c,
                    },
                )
            })
            .collect();
        Self { prices }
    }
}

impl PriceTable {
    /// A table with no prices at all (every model unknown).
    pub fn empty() -> Self {
        Self {
            prices: BTreeMap::new(),
        }
    }

    /// Sets (or overrides) a model's price; a local model can be given a price of zero.
    pub fn set(&mut self, model: impl Into<String>, price: ModelPrice) {
        self.prices.insert(model.into(), price);
    }

    /// The price that applies to `model`: its own entry, else the longest entry it starts with.
    pub fn price(&self, model: &str) -> Option<ModelPrice> {
        if let Some(p) = self.prices.get(model) {
            return Some(*p);
        }
        self.prices
            .iter()
            .filter(|(name, _)| model.starts_with(name.as_str()))
            .max_by_key(|(name, _)| name.len())
            .map(|(_, p)| *p)
    }

    /// What `usage` costs on `model` in US dollars, or `None` when the model has no price.
    pub fn cost_usd(&self, model: &str, usage: Usage) -> Option<f64> {
        self.price(model).map(|p| {
            (usage.prompt_tokens as f64 * p.prompt_per_mtok
                + usage.completion_tokens as f64 * p.completion_per_mtok)
                / 1e6
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cost_uses_the_longest_matching_family_and_overrides() {
        let mut t = PriceTable::default();
        let u = Usage {
            prompt_tokens: 1_000_000,
            completion_tokens: 500_000,
        };
        assert_eq!(t.cost_usd("gpt-4o", u), Some(2.5 + 5.0));
        let mini = t.cost_usd("gpt-4o-mini-2024-07-18", u).unwrap();
        assert!((mini - 0.45).abs() < 1e-12, "{mini}");
        assert_eq!(t.cost_usd("gemma3-270m", u), None);
        t.set(
            "gemma3-270m",
            ModelPrice {
                prompt_per_mtok: 0.0,
                completion_per_mtok: 0.0,
            },
        );
        assert_eq!(t.cost_usd("gemma3-270m", u), Some(0.0));
        let sum: Usage = [u, u].into_iter().sum();
        assert_eq!(sum.total(), 3_000_000);
    }
}
