//! Functions of time for wall kinematics: sums of constants, piecewise-linear tables and sinusoids.
//!
//! Each term has an exact value, derivative and integral, so a wall driven by a velocity function moves by
//! the exact integral over each step, and one driven by a position function is evaluated exactly.

use crate::error::{invalid, Result};

/// One term of a [`TimeFn`].
#[derive(Clone, Debug, PartialEq)]
pub enum Term {
    /// A constant c.
    Constant(f64),
    /// Linear interpolation through (t_k, v_k), held constant before the first and after the last point.
    PiecewiseLinear { t: Vec<f64>, v: Vec<f64> },
    /// amplitude * sin(2 pi freq t + phase).
    Sine {
        amplitude: f64,
        freq_hz: f64,
        phase: f64,
    },
}

/// A sum of terms; the empty sum is zero.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TimeFn {
    pub terms: Vec<Term>,
}

impl TimeFn {
    pub fn zero() -> Self {
        Self { terms: vec![] }
    }
    pub fn constant(c: f64) -> Self {
        Self {
            terms: vec![Term::Constant(c)],
        }
    }
    pub fn is_zero(&self) -> bool {
        self.terms.is_empty()
    }

    pub fn validate(&self, name: &str) -> Result<()> {
        for term in &self.terms {
            match term {
                Term::Constant(c) if !c.is_finite() => {
                    return Err(invalid(name, c, "a finite constant"))
                }
                Term::PiecewiseLinear { t, v } => {
                    if t.is_empty() || t.len() != v.len() {
                        return Err(invalid(
                            name,
                            format!("{} times / {} values", t.len(), v.len()),
                            "as many times as values, at least one",
                        ));
                    }
                    if t.windows(2).any(|w| w[1] <= w[0])
                        || t.iter().chain(v).any(|x| !x.is_finite())
                    {
                        return Err(invalid(
                            name,
                            "table",
                            "finite values at strictly increasing times",
                        ));
                    }
                }
                Term::Sine {
                    amplitude,
                    freq_hz,
                    phase,
                } if !(amplitude.is_finite()
                    && freq_hz.is_finite()
                    && *freq_hz >= 0.0
                    && phase.is_finite()) =>
                {
                    return Err(invalid(
                        name,
                        format!("sine({amplitude}, {freq_hz} Hz, {phase})"),
                        "finite amplitude and phase, frequency >= 0",
                    ));
                }
                _ => {}
            }
        }
        Ok(())
    }

    pub fn value(&self, t: f64) -> f64 {
        self.terms.iter().map(|term| term_value(term, t)).sum()
    }

    pub fn derivative(&self, t: f64) -> f64 {
        self.terms.iter().map(|term| term_derivative(term, t)).sum()
    }

    /// Exact integral from a to b.
    pub fn integral(&self, a: f64, b: f64) -> f64 {
        self.terms
            .iter()
            .map(|term| term_antiderivative(term, b) - term_antiderivative(term, a))
            .sum()
    }
}

fn term_value(term: &Term, t: f64) -> f64 {
    match term {
        Term::Constant(c) => *c,
        Term::Sine {
            amplitude,
            freq_hz,
            phase,
        } => amplitude * (std::f64::consts::TAU * freq_hz * t + phase).sin(),
        Term::PiecewiseLinear { t: ts, v } => {
            let n = ts.len();
            if t <= ts[0] {
                return v[0];
            }
            if t >= ts[n - 1] {
                return v[n - 1];
            }
            let k = ts.partition_point(|&x| x <= t) - 1;
            let s = (t - ts[k]) / (ts[k + 1] - ts[k]);
            v[k] + s * (v[k + 1] - v[k])
        }
    }
}

fn term_derivative(term: &Term, t: f64) -> f64 {
    match term {
        Term::Constant(_) => 0.0,
        Term::Sine {
            amplitude,
            freq_hz,
            phase,
        } => {
            let w = std::f64::consts::TAU * freq_hz;
            amplitude * w * (w * t + phase).cos()
        }
        Term::PiecewiseLinear { t: ts, v } => {
            let n = ts.len();
            if n < 2 || t < ts[0] || t >= ts[n - 1] {
                return 0.0;
            }
            let k = ts.partition_point(|&x| x <= t) - 1;
            (v[k + 1] - v[k]) / (ts[k + 1] - ts[k])
        }
    }
}

/// An antiderivative F with F(0) arbitrary but fixed; only differences are used.
fn term_antiderivative(term: &Term, t: f64) -> f64 {
    match term {
        Term::Constant(c) => c * t,
        Term::Sine {
            amplitude,
            freq_hz,
            phase,
        } => {
            if *freq_hz == 0.0 {
                return amplitude * phase.sin() * t;
            }
            let w = std::f64::consts::TAU * freq_hz;
            -amplitude / w * (w * t + phase).cos()
        }
        Term::PiecewiseLinear { t: ts, v } => {
            // Integral from ts[0] to t (negative before ts[0]).
            let n = ts.len();
            if t <= ts[0] {
                return v[0] * (t - ts[0]);
            }
            let mut acc = 0.0;
            for k in 0..n - 1 {
                if t <= ts[k + 1] {
                    let vt = term_value(term, t);
                    return acc + 0.5 * (v[k] + vt) * (t - ts[k]);
                }
                acc += 0.5 * (v[k] + v[k + 1]) * (ts[k + 1] - ts[k]);
            }
            acc + v[n - 1] * (t - ts[n - 1])
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integral_matches_quadrature() {
        let f = TimeFn {
            terms: vec![
                Term::Constant(0.3),
                Term::PiecewiseLinear {
                    t: vec![0.0, 1.0, 2.0],
                    v: vec![0.0, 2.0, -1.0],
                },
                Term::Sine {
                    amplitude: 0.5,
                    freq_hz: 3.0,
                    phase: 0.2,
                },
            ],
        };
        let (a, b) = (-0.5, 2.7);
        let n = 200_000;
        let h = (b - a) / n as f64;
        let quad: f64 = (0..n).map(|k| f.value(a + (k as f64 + 0.5) * h) * h).sum();
        assert!(
            (quad - f.integral(a, b)).abs() < 1e-8,
            "{quad} vs {}",
            f.integral(a, b)
        );
        let t = 0.7;
        let num = (f.value(t + 1e-6) - f.value(t - 1e-6)) / 2e-6;
        assert!((num - f.derivative(t)).abs() < 1e-5);
    }
}
