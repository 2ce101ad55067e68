//! Receptive-field kernels as functions of q = (x - c)^T D (x - c), with the
//! first two derivatives that the metric gradient needs.

use crate::params::Kernel;

/// Activation w(q) and its derivatives dw/dq, d2w/dq2.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Activation {
    pub w: f64,
    pub dwdq: f64,
    pub d2wdq2: f64,
}

/// Evaluates the kernel. `bisquare_support` is where the BiSquare kernel
/// reaches zero (2 in RFWR, 4 in LWPR, as in the references).
#[inline]
pub(crate) fn activation(kernel: Kernel, q: f64, bisquare_support: f64) -> Activation {
    match kernel {
        Kernel::Gaussian => {
            let w = (-0.5 * q).exp();
            Activation {
                w,
                dwdq: -0.5 * w,
                d2wdq2: 0.25 * w,
            }
        }
        Kernel::BiSquare => {
            let s = bisquare_support;
            if q < s {
                let a = 1.0 - q / s;
                Activation {
                    w: a * a,
                    dwdq: -2.0 * a / s,
                    d2wdq2: 2.0 / (s * s),
                }
            } else {
                Activation {
                    w: 0.0,
                    dwdq: 0.0,
                    d2wdq2: 0.0,
                }
            }
        }
    }
}

/// Only the activation, skipping `exp` where the result cannot matter:
/// beyond `q_skip` every caller treats the field as inactive.
#[inline]
pub(crate) fn weight(kernel: Kernel, q: f64, bisquare_support: f64, q_skip: f64) -> f64 {
    match kernel {
        Kernel::Gaussian if q > q_skip => 0.0,
        Kernel::Gaussian => (-0.5 * q).exp(),
        Kernel::BiSquare if q < bisquare_support => {
            let a = 1.0 - q / bisquare_support;
            a * a
        }
        Kernel::BiSquare => 0.0,
    }
}

/// The q beyond which a Gaussian activation is below `w_min`.
pub(crate) fn gaussian_q_for(w_min: f64) -> f64 {
    -2.0 * w_min.ln()
}
