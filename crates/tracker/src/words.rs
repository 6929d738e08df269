//! Whole-word correction of the typed text, by a noisy channel: each typed word `t` becomes the word
//! `w` of a frequency list that maximises `ln P(w) + ln P(t | w)`.
//!
//! - `P(w)`: the word's frequency in the list shipped in `data/words_en.txt` (the 20,000 most frequent
//!   English words of letters a–z, with Zipf frequencies, from wordfreq 3.1.1 by Robyn Speer; CC BY-SA
//!   4.0, see the file's header).
//! - `P(t | w)`, a touch model on the layout's key positions, as the cost of the cheapest alignment
//!   of `t` with `w` (weighted edit distance, in nats): a letter typed as the neighbouring key costs
//!   `d² / 2σ²` plus a constant, `d` the distance between the two keys' centres in key pitches and σ
//!   half a pitch (the tracked fingertips' errors are about a pitch at worst, docs/TRACKER.md); a
//!   letter of `w` not typed at all (a missed press) costs [`MISSED`]; a typed letter that `w` does
//!   not have (a phantom press) costs [`EXTRA`], less when it repeats the letter before it (a press
//!   counted twice).
//!
//! Words are what lies between spaces. A typed word may also be two words whose space press was
//! missed (`helloworld`): every split into two pieces is a candidate reading too, each piece a word
//! of the list or the most probable word for it, at the two pieces' log-probabilities and costs plus
//! [`MISSED`] for the space. A typed word is kept as typed when it is a word of the list,
//! does not end in a letter or has fewer than two (a number, a word followed by a full stop), has a
//! character that is no key of the layout, is longer than [`MAX_WORD`], or when the most probable
//! reading misses it by more than [`MAX_COST`] (a word mangled further is better left for the reader
//! than replaced by a guess). Candidates differ in length from the
//! typed word by at most [`MAX_LENGTH_CHANGE`]. A digit or punctuation key inside a word of letters
//! (`w9rld`, `hel.o`) is a press that landed a row off, and the touch model prices it like any other
//! key: `9` lies next to `o`, `.` next to `l`.

use std::sync::OnceLock;

use crate::keyboard::key_cells;

/// Cost (nats) of a letter of the word that was not typed.
pub const MISSED: f64 = 2.5;
/// Cost (nats) of a typed letter the word does not have.
pub const EXTRA: f64 = 3.0;
/// Cost (nats) of a typed letter repeating the one before it that the word does not have.
pub const REPEATED: f64 = 1.5;
/// Constant part of the cost of a letter typed as another key (nats).
pub const SUBSTITUTED: f64 = 1.0;
/// The touch model's spread (key pitches).
pub const SIGMA_PITCH: f64 = 0.5;
/// Longest word corrected.
pub const MAX_WORD: usize = 24;
/// Largest change of length considered.
pub const MAX_LENGTH_CHANGE: usize = 2;
/// A typed word is replaced only by a word it misses by at most this much (nats): about one missed
/// press, or one or two presses on a neighbouring key.
pub const MAX_COST: f64 = 4.0;

/// A word list with log-probabilities.
#[derive(Debug, Clone)]
pub struct WordModel {
    /// (letters, ln P), by the list's order
    words: Vec<(Vec<u8>, f64)>,
    /// key centres (pitch units) by ASCII code (NaN: no key)
    keys: [(f64, f64); 128],
}

impl WordModel {
    /// The shipped English list (parsed once).
    pub fn english() -> &'static WordModel {
        static MODEL: OnceLock<WordModel> = OnceLock::new();
        MODEL.get_or_init(|| {
            WordModel::parse(include_str!("../data/words_en.txt"))
                .unwrap_or_else(|e| panic!("the shipped word list is malformed: {e}"))
        })
    }

    /// Parses `word zipf` lines (`#` comments and blank lines ignored); the error names the line.
    pub fn parse(text: &str) -> Result<WordModel, String> {
        let mut words = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let mut parts = line.split_whitespace();
            let (Some(word), Some(zipf), None) = (parts.next(), parts.next(), parts.next()) else {
                return Err(format!("line {}: expected `word zipf`", n + 1));
            };
            if word.len() > MAX_WORD || !word.bytes().all(|b| b.is_ascii_lowercase()) {
                return Err(format!("line {}: {word:?} is not a word of letters a-z", n + 1));
            }
            let zipf: f64 = zipf.parse().map_err(|_| format!("line {}: {zipf:?} is not a number", n + 1))?;
            if !zipf.is_finite() {
                return Err(format!("line {}: the frequency is not finite", n + 1));
            }
            // Zipf = log10 of occurrences per 10⁹ words
            words.push((word.as_bytes().to_vec(), (zipf - 9.0) * std::f64::consts::LN_10));
        }
        if words.is_empty() {
            return Err("no words".into());
        }
        let mut keys = [(f64::NAN, f64::NAN); 128];
        for cell in key_cells() {
            if cell.key.is_ascii() && cell.key != ' ' {
                keys[cell.key as usize] = (cell.u, cell.v);
            }
        }
        Ok(WordModel { words, keys })
    }

    /// The cost (nats) of typing `typed` for `word`: the cheapest alignment (see the module's
    /// documentation). Keys of the layout (lower case); any other character costs as a key
    /// infinitely far away.
    pub fn channel_cost(&self, typed: &[u8], word: &[u8]) -> f64 {
        let m = word.len();
        let at = |c: u8| self.keys.get(c as usize).copied().unwrap_or((f64::NAN, f64::NAN));
        let sub = |a: u8, b: u8| {
            if a == b {
                return 0.0;
            }
            let (p, q) = (at(a), at(b));
            let d2 = (p.0 - q.0).powi(2) + (p.1 - q.1).powi(2);
            if d2.is_nan() {
                return f64::INFINITY;
            }
            SUBSTITUTED + d2 / (2.0 * SIGMA_PITCH * SIGMA_PITCH)
        };
        // cost[i][j]: typed[..i] for word[..j], a row at a time
        let mut row: Vec<f64> = (0..=m).map(|j| j as f64 * MISSED).collect();
        let mut next = vec![0.0; m + 1];
        for (i, &t) in typed.iter().enumerate() {
            let extra = if i > 0 && t == typed[i - 1] { REPEATED } else { EXTRA };
            next[0] = row[0] + extra;
            for (j, &w) in word.iter().enumerate() {
                next[j + 1] = (row[j] + sub(t, w)).min(row[j + 1] + extra).min(next[j] + MISSED);
            }
            std::mem::swap(&mut row, &mut next);
        }
        row[m]
    }

    /// The word that best explains `typed` (kept as typed when it is not a word of letters, perhaps
    /// with a key pressed a row off inside: see the module's documentation) — or two words, when the
    /// space between them was missed: `helloworld` is `hello world` with one press missed.
    pub fn correct_word(&self, typed: &str) -> String {
        let lower = typed.to_ascii_lowercase();
        let letters = lower.bytes().filter(u8::is_ascii_lowercase).count();
        let keys = lower.bytes().all(|b| self.keys.get(b as usize).is_some_and(|k| k.0.is_finite()));
        let ends_in_letter = lower.bytes().last().is_some_and(|b| b.is_ascii_lowercase());
        if lower.len() > MAX_WORD || !keys || !ends_in_letter || letters < 2.min(lower.len()) {
            return typed.to_string();
        }
        let t = lower.as_bytes();
        // a word of the list is kept as typed
        if self.log_p(t).is_some() {
            return typed.to_string();
        }
        // the most probable reading: one word, or two with the space between them missed (each a word
        // of the list or the most probable reading of its half); kept only when it is a near miss (a
        // word the typing mangled further is kept as typed)
        let mut best: Option<(f64, f64, String)> =
            self.nearest(t).map(|(score, cost, w)| (score, cost, String::from_utf8_lossy(w).into_owned()));
        for i in 1..t.len() {
            let (left, right) = t.split_at(i);
            let Some((ls, lc, lw)) = self.nearest_or_same(left) else { continue };
            let Some((rs, rc, rw)) = self.nearest_or_same(right) else { continue };
            let score = ls + rs - MISSED;
            if best.as_ref().is_none_or(|b| score > b.0) {
                let words = format!("{} {}", String::from_utf8_lossy(lw), String::from_utf8_lossy(rw));
                best = Some((score, lc + rc + MISSED, words));
            }
        }
        match best {
            Some((_, cost, words)) if cost <= MAX_COST => words,
            _ => typed.to_string(),
        }
    }

    /// ln P of a word of the list.
    fn log_p(&self, word: &[u8]) -> Option<f64> {
        self.words.iter().find(|(w, _)| w.as_slice() == word).map(|(_, p)| *p)
    }

    /// The word of the list that best explains `t`: (ln P − cost, cost, word).
    fn nearest(&self, t: &[u8]) -> Option<(f64, f64, &[u8])> {
        let mut best: Option<(f64, f64, &[u8])> = None;
        for (word, log_p) in &self.words {
            if word.len().abs_diff(t.len()) > MAX_LENGTH_CHANGE {
                continue;
            }
            // the cost only lowers the score: skip what cannot beat the best
            if best.is_some_and(|b| *log_p <= b.0) {
                continue;
            }
            let cost = self.channel_cost(t, word);
            let score = log_p - cost;
            if best.is_none_or(|b| score > b.0) {
                best = Some((score, cost, word));
            }
        }
        best
    }

    /// `t` itself when it is a word of the list (cost 0), else [`WordModel::nearest`]; a piece that is
    /// no word of letters is nothing.
    fn nearest_or_same<'a>(&'a self, t: &'a [u8]) -> Option<(f64, f64, &'a [u8])> {
        if !t.iter().all(u8::is_ascii_lowercase) {
            return None;
        }
        match self.log_p(t) {
            Some(p) => Some((p, 0.0, t)),
            None => self.nearest(t),
        }
    }

    /// Every word of `text` (split at spaces, the spaces kept) corrected.
    pub fn correct_text(&self, text: &str) -> String {
        text.split(' ').map(|w| self.correct_word(w)).collect::<Vec<_>>().join(" ")
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    #[test]
    fn frequent_words_stay_and_near_misses_are_corrected() {
        let model = WordModel::english();
        for w in ["the", "hello", "world", "quick", "brown", "fox", "jumps", "over", "lazy", "dog"] {
            assert_eq!(model.correct_word(w), w);
        }
        // a neighbouring key, a missed press, a press counted twice
        assert_eq!(model.correct_word("hrllo"), "hello");
        // too far from any word: kept
        assert_eq!(model.correct_word("vckbow"), "vckbow");
        // two words run together (the space missed): one missed press
        assert_eq!(model.correct_word("helloworld"), "hello world");
        assert_eq!(model.correct_word("jumpquickly"), "jump quickly");
        assert_eq!(model.correct_text("the five boxing wizards jumpquickly"), "the five boxing wizards jump quickly");
        // a word with a press too many is more probable than two words, one of them rare: `jumps`,
        // not `jump sa`; `openzoo` stays (`open` with three phantom presses is the most probable
        // reading, and too far), and no word splits into two rare pieces of the list
        assert_eq!(model.correct_word("jumpsa"), "jumps");
        assert_eq!(model.correct_word("openzoo"), "openzoo");
        assert_eq!(model.correct_text("jigs aebr jackdas"), "jigs aebr jackdas");
        // a word with the space missed and a letter missed as well: two presses missed, kept
        assert_eq!(model.correct_word("elloworld"), "elloworld");
        assert_eq!(model.correct_word("wrld"), "world");
        assert_eq!(model.correct_word("quicck"), "quick");
        assert_eq!(model.correct_text("hrllo wprld"), "hello world");
        // a key a row off inside a word: a near miss like another
        assert_eq!(model.correct_text("hel.o w9rld"), "hello world");
        assert_eq!(model.correct_word("2uick"), "quick");
        // a number, a full stop after a word, a character of no key: kept
        assert_eq!(model.correct_word("x1"), "x1");
        assert_eq!(model.correct_word("2026"), "2026");
        assert_eq!(model.correct_word("end."), "end.");
        assert_eq!(model.correct_word("h\u{e9}llo"), "h\u{e9}llo");
        assert_eq!(model.correct_text(""), "");
    }

    #[test]
    fn the_channel_prefers_near_keys() {
        let model = WordModel::english();
        // 'r' is next to 'e', 'p' is far from it
        assert!(model.channel_cost(b"hrllo", b"hello") < model.channel_cost(b"hpllo", b"hello"));
        assert_eq!(model.channel_cost(b"hello", b"hello"), 0.0);
        assert_eq!(model.channel_cost(b"", b"abc"), 3.0 * MISSED);
    }

    #[test]
    fn malformed_lists_are_errors() {
        assert!(WordModel::parse("").is_err());
        assert!(WordModel::parse("hello").is_err_and(|e| e.contains("line 1")));
        assert!(WordModel::parse("# c\nhello x").is_err_and(|e| e.contains("line 2")));
        assert!(WordModel::parse("Hello 4").is_err());
        assert!(WordModel::parse("hello NaN").is_err());
    }

    proptest! {
        #[test]
        fn arbitrary_text_never_panics_and_splits_words_at_most_in_two(text in "[a-z ,.;/0-9]{0,40}") {
            let corrected = WordModel::english().correct_text(&text);
            let (typed, now) = (text.split(' ').count(), corrected.split(' ').count());
            prop_assert!(now >= typed && now <= 2 * typed, "{:?} → {:?}", text, corrected);
            // a word of the list stays as it is
            for w in text.split(' ') {
                if WordModel::english().log_p(w.as_bytes()).is_some() {
                    prop_assert!(corrected.split(' ').any(|c| c == w), "{:?} → {:?}", text, corrected);
                }
            }
        }
    }
}
