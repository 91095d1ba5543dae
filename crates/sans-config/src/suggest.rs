/// The candidate closest to `name`, when it is close enough to be a typo of it.
///
/// Uses Jaro-Winkler similarity (0.8 or more) so `atract` finds `attract` and
/// `count` does not find `comm_range_m`.
pub fn suggest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    candidates
        .into_iter()
        .map(|c| (strsim::jaro_winkler(name, c), c))
        .filter(|(score, _)| *score >= 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, c)| c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_miss_is_suggested() {
        assert_eq!(suggest("atract", ["goto", "attract", "disperse"]), Some("attract"));
        assert_eq!(suggest("zzz", ["goto", "attract"]), None);
    }
}
