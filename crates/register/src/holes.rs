//! Depth guesses for narrow depth holes, so the colour (and thermal) camera can be sampled there.
//!
//! A time-of-flight or structured-light depth camera leaves a band without depth beside the
//! near side of every depth edge: the background there is shadowed from its emitter, or the
//! mixed return is rejected (Kinect V2: typically 5-15 % of the pixels, on object edges, where
//! the corners are). The colour camera sees that background. Blank, those pixels take away
//! the keypoints a tracker would find on the edge; ORB-SLAM keeps such keypoints as features
//! without depth. To sample their colour from a camera with a baseline, a hole needs a depth:
//! the farther of the depths that bound it along its row (else along its column), i.e. the
//! background, since the foreground edge casts the shadow. Guesses never enter the depth
//! image; the registered pixel keeps depth 0. A guess that is wrong because the hole really
//! was on the foreground is caught by the z-buffer: the foreground's own points are nearer in
//! the target camera, so the guessed point is occluded and stays invalid.

/// `out` = `depth` with every run of zeros at most `max_gap` pixels long that has measured
/// depth on both ends filled with the larger end depth: first along rows, then, for what is
/// left, along columns (ends taken from measured depth only). Nothing is filled when
/// `max_gap` is 0. Runs touching the image border stay holes (one end is unknown).
pub(crate) fn fill_narrow_holes(depth: &[f32], width: usize, max_gap: usize, out: &mut Vec<f32>) {
    out.clear();
    out.extend_from_slice(depth);
    if max_gap == 0 || width == 0 {
        return;
    }
    let height = depth.len() / width;
    // Rows.
    for r in 0..height {
        let row = &depth[r * width..(r + 1) * width];
        let filled = &mut out[r * width..(r + 1) * width];
        fill_runs(width, max_gap, |j| row[j], |j, z| filled[j] = z);
    }
    // Columns, for pixels the rows left empty.
    for c in 0..width {
        let at = |i: usize| i * width + c;
        fill_runs(
            height,
            max_gap,
            |i| depth[at(i)],
            |i, z| {
                let o = &mut out[at(i)];
                if *o <= 0.0 {
                    *o = z;
                }
            },
        );
    }
}

/// Along one line of `n` samples read by `get`, every run of non-positive samples at most
/// `max_gap` long, bounded on both sides by positive samples, is handed to `set` with the
/// larger bound.
fn fill_runs(
    n: usize,
    max_gap: usize,
    get: impl Fn(usize) -> f32,
    mut set: impl FnMut(usize, f32),
) {
    let mut last_valid: Option<usize> = None;
    for j in 0..n {
        let z = get(j);
        // NaN is no measurement either.
        if z.is_nan() || z <= 0.0 {
            continue;
        }
        if let Some(a) = last_valid {
            let gap = j - a - 1;
            if gap > 0 && gap <= max_gap {
                let fill = get(a).max(z);
                for k in a + 1..j {
                    set(k, fill);
                }
            }
        }
        last_valid = Some(j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn narrow_runs_take_the_far_bound_and_wide_or_open_runs_stay() {
        // Row: border hole, 2-px hole between 1 m and 3 m, 4-px hole (too wide for 3).
        let d = [0.0, 1.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0];
        let mut out = Vec::new();
        fill_narrow_holes(&d, d.len(), 3, &mut out);
        assert_eq!(
            out,
            vec![0.0, 1.0, 3.0, 3.0, 3.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0]
        );
        fill_narrow_holes(&d, d.len(), 0, &mut out);
        assert_eq!(out, d.to_vec());
    }

    #[test]
    fn columns_fill_what_rows_cannot() {
        // 3x3 with the middle column empty in the top two rows and a row hole at the border.
        #[rustfmt::skip]
        let d = [
            2.0, 0.0, 2.0,
            2.0, 0.0, 0.0,
            2.0, 5.0, 2.0,
        ];
        let mut out = Vec::new();
        fill_narrow_holes(&d, 3, 2, &mut out);
        // The top hole lies between 2 and 2 in its row. The row below runs to the border, so
        // its column decides: the right one is bounded (2 and 2), the middle one is not.
        #[rustfmt::skip]
        let expect = [
            2.0, 2.0, 2.0,
            2.0, 0.0, 2.0,
            2.0, 5.0, 2.0,
        ];
        assert_eq!(out, expect.to_vec());
        // A column bounded on both ends fills.
        #[rustfmt::skip]
        let d = [
            1.0, 4.0, 1.0,
            0.0, 0.0, 0.0,
            1.0, 2.0, 1.0,
        ];
        fill_narrow_holes(&d, 3, 2, &mut out);
        #[rustfmt::skip]
        let expect = [
            1.0, 4.0, 1.0,
            1.0, 4.0, 1.0,
            1.0, 2.0, 1.0,
        ];
        assert_eq!(out, expect.to_vec());
    }
}
