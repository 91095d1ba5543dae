//! The registry: a scenario's `kind = "..."` to a behaviour.

use std::sync::Arc;

use sans_config::{ConfigError, TableReader, suggest};

use crate::behavior::{Behavior, Weighting};

/// Builds a behaviour from its `[[behavior]]` table (its own keys) and the
/// weighting the registry already read (`gain`, `normalize`).
pub type Constructor =
    Arc<dyn Fn(&mut TableReader<'_>, Weighting) -> Result<Box<dyn Behavior>, ConfigError> + Send + Sync>;

/// A behaviour as a scenario configured it.
pub struct Configured {
    /// Its `kind`.
    pub kind: String,
    /// The behaviour.
    pub behavior: Box<dyn Behavior>,
    /// Its gain and normalisation.
    pub weighting: Weighting,
}

impl std::fmt::Debug for Configured {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Configured")
            .field("kind", &self.kind)
            .field("weighting", &self.weighting)
            .finish_non_exhaustive()
    }
}

/// Maps behaviour kinds to constructors, in registration order.
#[derive(Clone)]
pub struct Registry {
    entries: Vec<(String, Constructor)>,
}

impl std::fmt::Debug for Registry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.kinds()).finish()
    }
}

impl Default for Registry {
    fn default() -> Self {
        Self::builtin()
    }
}

impl Registry {
    /// The behaviours of the thesis and of model.md's "More behaviours". One line per
    /// behaviour: add yours here.
    #[must_use]
    pub fn builtin() -> Self {
        let mut r = Self { entries: Vec::new() };
        r.register("goto", crate::goto::build);
        r.register("attract", crate::attract::build);
        r.register("disperse", crate::disperse::build);
        r.register("find_max", crate::find_max::build);
        r.register("find_min", crate::find_min::build);
        r.register("contour", crate::contour::build);
        r.register("align", crate::align::build);
        r.register("cohere", crate::cohere::build);
        r.register("wander", crate::wander::build);
        r.register("momentum", crate::momentum::build);
        r.register("ridge", crate::ridge::build);
        r.register("trench", crate::trench::build);
        r.register("saddle", crate::saddle::build);
        r.register("front", crate::front::build);
        r.register("avoid_marks", crate::avoid_marks::build);
        r.register("avoid_adaptive", crate::avoid_adaptive::build);
        r.register("heading", crate::heading::build);
        r.register("stay_within", crate::stay_within::build);
        r.register("cluster", crate::cluster::build);
        r
    }

    /// Adds (or replaces) a kind.
    pub fn register<F>(&mut self, kind: &str, constructor: F)
    where
        F: Fn(&mut TableReader<'_>, Weighting) -> Result<Box<dyn Behavior>, ConfigError> + Send + Sync + 'static,
    {
        let constructor: Constructor = Arc::new(constructor);
        match self.entries.iter_mut().find(|(k, _)| k == kind) {
            Some(entry) => entry.1 = constructor,
            None => self.entries.push((kind.to_string(), constructor)),
        }
    }

    /// The kinds known, in registration order.
    pub fn kinds(&self) -> impl Iterator<Item = &str> {
        self.entries.iter().map(|(k, _)| k.as_str())
    }

    /// Builds the behaviour a `[[behavior]]` table describes: reads `kind`, `gain`
    /// (default 1) and `normalize` (default false), then the kind's own keys, and
    /// rejects any key left over.
    pub fn build(&self, mut r: TableReader<'_>) -> Result<Configured, ConfigError> {
        let kind = r.req_string("kind")?;
        let Some((_, constructor)) = self.entries.iter().find(|(k, _)| k == kind) else {
            let list = self.kinds().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ");
            let hint = suggest(kind, self.kinds()).map(|s| format!("; did you mean `{s}`?")).unwrap_or_default();
            return Err(r.error("kind", format!("unknown behaviour `{kind}`, expected one of {list}{hint}")));
        };
        let weighting = Weighting { gain: r.f64_or("gain", 1.0)?, normalize: r.bool_or("normalize", false)? };
        let behavior = constructor(&mut r, weighting)?;
        r.finish()?;
        Ok(Configured { kind: kind.to_string(), behavior, weighting })
    }
}
