//! The line conventions every text format here shares (TUM trajectories and image lists,
//! association files, KITTI, EuRoC): blank lines and `#` comments carry no data, surrounding
//! white space is dropped, errors give 1-based line numbers.

use crate::error::CoreError;
use std::path::Path;

/// The data lines of `text` as (1-based line number, trimmed content). A byte-order mark that
/// some editors put before the first line is dropped with it.
pub(crate) fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim().trim_start_matches('\u{feff}').trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
}

/// A parse error at `line` of `path`.
pub(crate) fn parse_error(path: &Path, line: usize, message: String) -> CoreError {
    CoreError::Parse {
        path: path.to_path_buf(),
        line,
        message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comments_blank_lines_and_a_byte_order_mark_carry_no_data() {
        let text = "\u{feff}# header\n\n  1 2  \n\t# indented comment\n3 4\n";
        let lines: Vec<_> = data_lines(text).collect();
        assert_eq!(lines, vec![(3, "1 2"), (5, "3 4")]);
        let first = "\u{feff}1 2\n";
        assert_eq!(data_lines(first).collect::<Vec<_>>(), vec![(1, "1 2")]);
    }
}
