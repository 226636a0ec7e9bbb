//! End stops of a mechanism: a stiff penalty contact with Hunt-Crossley damping.
//!
//! Units: the mechanism's generalised coordinate q (m or rad), force or torque (N or N m).
//!
//! ```text
//! penetration  d = lo - q (below lo), q - hi (above hi), 0 inside [lo, hi]
//! F_stop       = max(0, k d + lambda d d'),   lambda = 3/2 alpha k     (Hunt-Crossley, n = 1)
//! ```
//!
//! pushing back into [lo, hi]. `k` is the stop stiffness, `alpha` (s/m or s/rad) the
//! Hunt-Crossley damping factor: an impact at speed v rebounds with a restitution of about
//! `1 - alpha v` (Hunt and Crossley, J. Appl. Mech. 42, 1975; Marhefka and Orin, 1999).
//!
//! # It cannot inject energy
//! With the stop's potential `k d^2 / 2` the power balance of the moving body is
//! `d/dt (E_kin + k d^2 / 2) = -lambda d d'^2 <= 0` while the force is positive, and
//! `= k d d' <= 0` where the clamp `max(0, .)` acts (only while leaving, d' < 0: the stop never
//! pulls). The damping is proportional to the penetration, so the force starts at zero on
//! contact (no jump, unlike a linear dashpot) and the body cannot stick to the stop.
//!
//! # Step size and event location
//! Explicit RK4 resolves the contact oscillation `omega_c = sqrt(k / M)` for `h omega_c <=
//! 2.8`; [`Stop::rate`] gives `omega_c` for the stability check. A contact that starts in the
//! middle of a step makes the right-hand side non-smooth inside it and degrades RK4's order,
//! so the system locates the event: [`Stop::gap`] changes sign over such a step, the step is
//! redone as two steps split at the (linearly interpolated) instant of contact. The bound on
//! the penetration of an impact at speed v against a static force F is `F / k + v sqrt(M / k)`
//! ([`Stop::penetration_bound`]).

/// Two end stops at `lo` and `hi`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stop {
    pub lo: f64,
    pub hi: f64,
    /// Contact stiffness k, N/m (N m/rad).
    pub stiffness: f64,
    /// Hunt-Crossley damping factor alpha, s/m (s/rad).
    pub damping: f64,
}

impl Stop {
    /// Contact force on the body, positive towards +q.
    pub fn force(&self, q: f64, qd: f64) -> f64 {
        let lambda = 1.5 * self.damping * self.stiffness;
        if q < self.lo {
            let d = self.lo - q;
            (self.stiffness * d - lambda * d * qd).max(0.0)
        } else if q > self.hi {
            let d = q - self.hi;
            -(self.stiffness * d + lambda * d * qd).max(0.0)
        } else {
            0.0
        }
    }

    /// Potential energy stored in the contact, J.
    pub fn energy(&self, q: f64) -> f64 {
        let d = (self.lo - q).max(q - self.hi).max(0.0);
        0.5 * self.stiffness * d * d
    }

    /// Distance to the nearer stop, negative in contact.
    pub fn gap(&self, q: f64) -> f64 {
        (q - self.lo).min(self.hi - q)
    }

    /// Contact angular frequency sqrt(k / M) with moving mass (inertia) `mass`, 1/s.
    pub fn rate(&self, mass: f64) -> f64 {
        (self.stiffness / mass).sqrt()
    }

    /// Largest penetration of an impact at speed `speed` against a static force `force`.
    pub fn penetration_bound(&self, mass: f64, speed: f64, force: f64) -> f64 {
        force.abs() / self.stiffness + speed.abs() / self.rate(mass)
    }
}
