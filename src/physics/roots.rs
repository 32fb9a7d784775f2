//! Safeguarded scalar root finding shared by the theory engine.

/// A root found by [`newton_bracketed`], with the number of function evaluations it took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Root {
    pub x: f64,
    pub evaluations: usize,
}

/// Finds the root of an *increasing* function on `[lo, hi]` (`f(lo) <= 0 <= f(hi)`, not checked
/// at the ends: the caller knows the signs from the physics) starting from `x0`.
///
/// Newton steps are taken while they stay inside the bracket and at least halve from one step
/// to the next; otherwise the step is a bisection of the bracket of evaluated points (after
/// Numerical Recipes' `rtsafe`). `f` returns `(value, derivative)`. Iteration stops when a
/// Newton step is below `rel_tol * |x| + abs_tol`, when Newton steps stall below `1e-9 |x|`
/// (the rounding-noise floor of `f`), when the bracket has collapsed to adjacent floats, or
/// when `f` is exactly zero. Bisection halves the bracket every step, so the cap of 300
/// evaluations is not reached for a finite f64 bracket.
pub fn newton_bracketed(
    mut f: impl FnMut(f64) -> (f64, f64),
    mut lo: f64,
    mut hi: f64,
    x0: f64,
    rel_tol: f64,
    abs_tol: f64,
) -> Root {
    debug_assert!(lo < hi, "empty bracket [{lo}, {hi}]");
    let mut x = if x0 > lo && x0 < hi { x0 } else { 0.5 * (lo + hi) };
    let mut previous_step = hi - lo;
    let mut evaluations = 0;
    for _ in 0..300 {
        let (value, slope) = f(x);
        evaluations += 1;
        if value == 0.0 {
            break;
        }
        if value < 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        let newton = x - value / slope;
        let step = newton - x;
        let tolerance = rel_tol * newton.abs() + abs_tol;
        if slope > 0.0 && step.abs() <= tolerance {
            // Converged; `newton` may round onto the end of the bracket `x` just became.
            x = newton.clamp(lo, hi);
            break;
        }
        if slope > 0.0 && newton > lo && newton < hi {
            if step.abs() <= 0.5 * previous_step.abs() {
                previous_step = step;
                x = newton;
                continue;
            }
            // Newton stopped shrinking: either it is far off (bisect) or it has reached the
            // noise floor of `f`, where its steps are rounding noise and the iterate is as good
            // as f64 allows (stop: a bisection from here would throw the iterate away).
            if step.abs() <= 1e-9 * (newton.abs() + abs_tol) {
                x = newton;
                break;
            }
        }
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        previous_step = mid - x;
        x = mid;
    }
    Root { x, evaluations }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_cube_root_of_two_to_full_precision() {
        let root = newton_bracketed(|x| (x * x * x - 2.0, 3.0 * x * x), 0.0, 2.0, 1.0, 1e-16, 0.0);
        assert!((root.x - 2f64.cbrt()).abs() <= 2.0 * f64::EPSILON);
        assert!(root.evaluations < 12, "took {} evaluations", root.evaluations);
    }

    #[test]
    fn falls_back_to_bisection_where_newton_misbehaves() {
        // atan has Newton cycles from far away; the bracket keeps it honest.
        let root = newton_bracketed(|x| (x.atan(), 1.0 / (1.0 + x * x)), -50.0, 80.0, 70.0, 1e-15, 1e-300);
        assert!(root.x.abs() < 1e-14, "root {}", root.x);
    }
}
