//! Actuators: the cylinder's force balance and catalogue forces, the muscle's catalogue points
//! and virtual-work consistency, the first law of a cylinder driven by the valve (supply
//! enthalpy = kinetic + potential + internal energy + exhaust enthalpy), end stops that keep
//! the piston in its stroke and never gain energy, the muscle pair moving both ways, the
//! minimum-volume stability check and the `fixed` actuator's unchanged bits.

use valve_sim::model::actuator::contact::Stop;
use valve_sim::model::actuator::cylinder::Cylinder;
use valve_sim::model::actuator::joint::MusclePair;
use valve_sim::model::actuator::muscle::{Muscle, MuscleLoad, CATALOGUE_GAUGE};
use valve_sim::model::gas::{KAPPA, P_ATM, R_AIR};
use valve_sim::model::{
    Actuated, ActuatedOutput, Actuator, ActuatorError, ConfigError, ThermoProcess, Valve,
    ValveParams,
};

fn valve(chambers: i64, assignments: &[&str]) -> ValveParams {
    let mut p = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    p.chambers = chambers;
    // the cylinder's chambers, small at its end stops, need 9 RK4 steps per 1 kHz tick
    p.substeps = 10;
    for a in assignments {
        p.set_assignment(a).unwrap();
    }
    p
}

fn run(sys: &mut Actuated, commands: &[f64], ticks: usize) -> Vec<ActuatedOutput> {
    for (i, &u) in commands.iter().enumerate() {
        sys.command(i, u).unwrap();
    }
    (0..ticks).map(|_| sys.step()).collect()
}

/// A frictionless cylinder.
fn frictionless() -> Cylinder {
    Cylinder {
        coulomb_friction: 0.0,
        static_friction: 0.0,
        ..Cylinder::dsnu_25()
    }
}

#[test]
fn dsnu_25_theoretical_forces_are_the_catalogue_values() {
    let c = Cylinder::dsnu_25();
    let ps = P_ATM + 6.0e5;
    // pi 25^2 / 4 = 490.87 mm^2, 490.87 - pi 10^2 / 4 = 412.33 mm^2, times 0.6 N/mm^2
    assert!((c.area_a() - 490.873_852e-6).abs() < 1e-12);
    assert!((c.area_b() - 412.334_036e-6).abs() < 1e-12);
    let advancing = c.pressure_force(ps, P_ATM);
    let retracting = c.pressure_force(P_ATM, ps);
    assert!((advancing - 294.52).abs() < 0.01, "{advancing}");
    assert!((retracting + 247.40).abs() < 0.01, "{retracting}");
}

/// Closed-centre hold: a frictionless piston pushed against a load by a partly filled chamber
/// A comes to rest inside its stroke where p_A A_A - p_B (A_A - A_rod) - p_atm A_rod = F_load
/// (only the viscous term, zero at rest, remains). Leakage off, so the closed valve holds the
/// masses exactly.
#[test]
fn cylinder_comes_to_rest_at_the_static_force_balance() {
    let p = valve(2, &["leak_opening=0"]);
    let c = Cylinder {
        load_force: 120.0,
        viscous_friction: 80.0,
        ..frictionless()
    };
    let mut sys = Actuated::new(&[p], Actuator::Cylinder(c)).unwrap();
    // fill A slowly until the piston is a third out, then close the valve
    sys.command(0, 6.0).unwrap();
    for _ in 0..2000 {
        if sys.step().joint.unwrap().position > c.stroke / 3.0 {
            break;
        }
    }
    let out = run(&mut sys, &[5.0], 3000);
    let last = out.last().unwrap();
    let j = last.joint.unwrap();
    assert!(
        j.position > 0.01 && j.position < c.stroke - 0.01,
        "not mid-stroke: {j:?}"
    );
    assert!(j.velocity.abs() < 1e-6, "{j:?}");
    let (pa, pb) = (last.valves[0].pressure_a, last.valves[0].pressure_b);
    let balance =
        pa * c.area_a() - pb * (c.area_a() - c.rod_area()) - P_ATM * c.rod_area() - c.load_force;
    assert!(
        balance.abs() < 1e-3,
        "residual {balance} N (p_A {pa}, p_B {pb})"
    );
    assert!((j.effort - c.load_force).abs() < 1e-3, "{j:?}");
}

/// Against the extended stop with the valve open: the stop carries the rest,
/// k d = p_A A_A - p_B A_B - p_atm A_rod - F_load, and p_A reaches the supply.
#[test]
fn cylinder_on_its_stop_carries_the_force_balance() {
    let p = valve(2, &[]);
    let c = Cylinder {
        load_force: 100.0,
        ..Cylinder::dsnu_25()
    };
    let mut sys = Actuated::new(std::slice::from_ref(&p), Actuator::Cylinder(c)).unwrap();
    let last = *run(&mut sys, &[10.0], 2000).last().unwrap();
    let j = last.joint.unwrap();
    let (pa, pb) = (last.valves[0].pressure_a, last.valves[0].pressure_b);
    assert!((pa / p.supply_pressure - 1.0).abs() < 1e-3, "{pa}");
    let stop = c.stop_stiffness * (j.position - c.stroke);
    let net = c.pressure_force(pa, pb) - c.load_force;
    assert!(j.velocity.abs() < 1e-6, "{j:?}");
    assert!((stop - net).abs() < 1e-3 * net, "stop {stop} N vs {net} N");
}

#[test]
fn muscle_forces_meet_the_catalogue_points() {
    let p6 = P_ATM + CATALOGUE_GAUGE;
    for (size, force) in [(10, 630.0), (20, 1500.0), (40, 6000.0)] {
        let m = Muscle::dmsp(size, 0.2).unwrap();
        assert!(
            (m.force(p6, 0.0) - force).abs() < 1e-6 * force,
            "DMSP-{size}"
        );
        assert!(m.force(p6, 0.25).abs() < 1e-9 * force, "DMSP-{size}");
        assert_eq!(m.force(p6, 0.3), 0.0, "tension only beyond eps_max");
        assert_eq!(m.force(P_ATM - 1e4, 0.1), 0.0, "tension only below ambient");
        // monotone: less force with more contraction and with less pressure
        assert!(m.force(p6, 0.1) < m.force(p6, 0.05));
        assert!(m.force(P_ATM + 3e5, 0.1) < m.force(p6, 0.1));
    }
    let m = Muscle::dmsp(20, 0.2).unwrap();
    assert!(
        (m.braid_angle.to_degrees() - 25.3).abs() < 0.05,
        "{}",
        m.braid_angle.to_degrees()
    );
    assert!((m.k - 1.446).abs() < 2e-3, "{}", m.k);
    assert!(Muscle::dmsp(30, 0.2).is_none());
}

/// Virtual work: F = -(p - p_atm) dV/dL = (p - p_atm) dV/deps / L0, with dV/deps from central
/// differences of the volume (step 1e-6, error O(1e-12) relative), inside the stroke; the
/// swept volume over the stroke is 0.92 pi r0^2 L0 (review).
#[test]
fn muscle_force_is_the_virtual_work_of_its_volume() {
    let m = Muscle::dmsp(20, 0.3).unwrap();
    let p = P_ATM + 4.0e5;
    let d = 1e-6;
    for i in 1..25 {
        let eps = 0.01 * i as f64;
        let dv_deps = (m.volume(eps + d) - m.volume(eps - d)) / (2.0 * d);
        // dL = -L0 deps
        let virtual_work = -(p - P_ATM) * dv_deps / (-m.length);
        let f = m.force(p, eps);
        assert!(
            (virtual_work - f).abs() < 1e-6 * f.max(1.0),
            "eps {eps}: {virtual_work} vs {f}"
        );
    }
    let swept = m.volume(0.25) - m.volume(0.0);
    let nominal = std::f64::consts::PI * m.radius * m.radius * m.length;
    assert!((swept / nominal - 0.92).abs() < 0.01, "{}", swept / nominal);
}

fn trapezoid(f: &[f64], dt: f64) -> (f64, f64) {
    let integral = f.windows(2).map(|w| 0.5 * (w[0] + w[1])).sum::<f64>() * dt;
    let curvature: f64 = f.windows(3).map(|w| (w[2] - 2.0 * w[1] + w[0]).abs()).sum();
    (integral, dt / 8.0 * curvature)
}

/// The energies of one sample: (net enthalpy flow in from supply minus out to exhaust, W;
/// stored energy: kinetic + potential (load, ambient on the rod, stop) + internal, J).
fn energies(c: &Cylinder, p: &ValveParams, o: &ActuatedOutput) -> (f64, f64) {
    let cp = KAPPA * R_AIR / (KAPPA - 1.0);
    let v = &o.valves[0];
    let g = v.edge_mass_flow;
    let [ta, tb] = o.temperatures[0];
    let (ts, te) = (p.supply_temperature, p.ambient_temperature);
    // an edge carries the enthalpy of its upstream side
    let edge = |g: f64, t_up: f64, t_down: f64| cp * g * if g > 0.0 { t_up } else { t_down };
    let flow = edge(g[0], ts, ta) - edge(g[1], ta, te) + edge(g[2], ts, tb) - edge(g[3], tb, te);
    let j = o.joint.unwrap();
    let internal =
        (v.pressure_a * o.volumes[0][0] + v.pressure_b * o.volumes[0][1]) / (KAPPA - 1.0);
    let potential = (c.load_force + c.ambient_pressure * c.rod_area()) * j.position
        + c.stop().energy(j.position);
    (
        flow,
        0.5 * c.mass * j.velocity * j.velocity + potential + internal,
    )
}

/// Runs the cylinder through fill, vent and reverse (hitting both stops) at 20 kHz output
/// ticks, one RK4 step each, and returns (integrated net enthalpy inflow, its quadrature error
/// bound, energy moved, the stored energy's change, the largest speed).
/// The cylinder is frictionless (no viscous term either) against a 50 N load, its stops damped
/// with `stop_damping`.
fn cylinder_energy(stop_damping: f64) -> (f64, f64, f64, f64, f64) {
    let c = Cylinder {
        viscous_friction: 0.0,
        stop_damping,
        load_force: 50.0,
        ..frictionless()
    };
    let p = valve(
        2,
        &[
            "leak_opening=0",
            "thermo_process=adiabatic",
            "rate_hz=20000",
            "substeps=1",
        ],
    );
    let mut sys = Actuated::new(std::slice::from_ref(&p), Actuator::Cylinder(c)).unwrap();
    let mut samples = vec![sys.output()];
    for (u, ticks) in [
        (8.0, 4000),
        (1.0, 4000),
        (6.5, 3000),
        (5.0, 1000),
        (2.5, 3000),
    ] {
        samples.extend(run(&mut sys, &[u], ticks));
    }
    let (flows, stored): (Vec<f64>, Vec<f64>) = samples.iter().map(|o| energies(&c, &p, o)).unzip();
    let (inflow, err) = trapezoid(&flows, 1.0 / p.rate_hz);
    let moved = flows.iter().map(|f| f.abs()).sum::<f64>() / p.rate_hz;
    let speed = samples
        .iter()
        .map(|o| o.joint.unwrap().velocity.abs())
        .fold(0.0, f64::max);
    let gain = stored[stored.len() - 1] - stored[0];
    (inflow, err, moved, gain, speed)
}

/// First law with friction and leakage off and a lossless stop (alpha = 0): the enthalpy
/// brought in from the supply minus that carried out to the exhaust equals the change of
/// kinetic + potential (load, ambient pressure on the rod, stop spring) + internal energy of
/// both chambers. Tolerance: the bound on the trapezoidal quadrature of the flows (RK4's own
/// error is far smaller); it fails if the p dV term, the p_atm A_rod term or the moving volume
/// in U = p V / (kappa - 1) is missing (each is percent of the energy moved).
#[test]
fn cylinder_obeys_the_first_law() {
    let (inflow, err, moved, gain, speed) = cylinder_energy(0.0);
    assert!(speed > 0.3, "the piston barely moved: {speed} m/s");
    assert!(
        (gain - inflow).abs() <= err + 1e-9 * moved,
        "stored energy gain {gain:e} J, net enthalpy inflow {inflow:e} J (bound {err:e} J, \
         moved {moved:e} J)"
    );
}

/// With Hunt-Crossley damping the stops only dissipate: what flowed in exceeds what is stored
/// by more than the quadrature bound (the stops took energy out), never less.
#[test]
fn damped_end_stops_only_dissipate() {
    let (inflow, err, moved, gain, _) = cylinder_energy(2.0);
    let dissipated = inflow - gain;
    assert!(
        dissipated > err + 1e-9 * moved,
        "dissipated {dissipated:e} J (bound {err:e} J)"
    );
}

/// A mass hitting a stop (no other force), integrated with RK4 at the contact's resolution:
/// it rebounds no faster than it came (to RK4's error at the contact's kink, 1e-6),
/// lossless (alpha = 0) to 1e-4, with damping slower;
/// the penetration stays within `v sqrt(M / k)`.
#[test]
fn an_impact_on_a_stop_does_not_gain_energy() {
    let rk4 = |q: &mut [f64; 2], h: f64, f: &dyn Fn(&[f64; 2]) -> [f64; 2]| {
        let add = |y: &[f64; 2], k: &[f64; 2], c: f64| [y[0] + c * k[0], y[1] + c * k[1]];
        let k1 = f(q);
        let k2 = f(&add(q, &k1, 0.5 * h));
        let k3 = f(&add(q, &k2, 0.5 * h));
        let k4 = f(&add(q, &k3, h));
        for i in 0..2 {
            q[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
    };
    for alpha in [0.0, 0.3, 3.0] {
        for v0 in [0.1, 1.0, 3.0] {
            let (mass, stop) = (
                1.0,
                Stop {
                    lo: 0.0,
                    hi: 0.1,
                    stiffness: 1e7,
                    damping: alpha,
                },
            );
            let mut s = [0.05, v0];
            let mut deepest: f64 = 0.0;
            let h = 0.01 / stop.rate(mass);
            let f = |s: &[f64; 2]| [s[1], stop.force(s[0], s[1]) / mass];
            while s[1] > 0.0 || s[0] > stop.hi {
                // a step into or out of contact is split at the contact instant, as the model's
                let start = s;
                rk4(&mut s, h, &f);
                let (g0, g1) = (stop.gap(start[0]), stop.gap(s[0]));
                if (g0 > 0.0) != (g1 > 0.0) {
                    let frac = g0 / (g0 - g1);
                    s = start;
                    rk4(&mut s, frac * h, &f);
                    rk4(&mut s, (1.0 - frac) * h, &f);
                }
                deepest = deepest.max(s[0] - stop.hi);
            }
            let rebound = -s[1];
            assert!(
                rebound <= v0 * (1.0 + 1e-6),
                "alpha {alpha}, v {v0}: rebound {rebound}"
            );
            if alpha == 0.0 {
                assert!(
                    (rebound / v0 - 1.0).abs() < 1e-4,
                    "lossless: {rebound} vs {v0}"
                );
            } else {
                assert!(rebound < 0.99 * v0, "alpha {alpha}: {rebound} vs {v0}");
            }
            assert!(deepest <= stop.penetration_bound(mass, v0, 0.0) * (1.0 + 1e-6));
        }
    }
}

/// Full stroke out and back at full opening: the piston never leaves [0, stroke] by more than
/// the contact's penetration bound (largest pneumatic force and the largest speed).
#[test]
fn the_piston_stays_within_its_stroke() {
    let c = Cylinder::dsnu_25();
    let p = valve(2, &[]);
    let mut sys = Actuated::new(std::slice::from_ref(&p), Actuator::Cylinder(c)).unwrap();
    let mut out = run(&mut sys, &[10.0], 800);
    out.extend(run(&mut sys, &[0.0], 800));
    let speed = out
        .iter()
        .map(|o| o.joint.unwrap().velocity.abs())
        .fold(0.0, f64::max);
    let force = p.supply_pressure * c.area_a();
    let bound = c.stop().penetration_bound(c.mass, speed, force);
    let (lo, hi) = out
        .iter()
        .map(|o| o.joint.unwrap().position)
        .fold((0.0f64, 0.0f64), |(a, b), y| (a.min(y), b.max(y)));
    assert!(speed > 0.3, "{speed}");
    assert!(
        hi > c.stroke - 1e-4 && hi <= c.stroke + bound,
        "max {hi} (bound {bound})"
    );
    assert!(lo < 1e-4 && lo >= -bound, "min {lo} (bound {bound})");
}

#[test]
fn the_muscle_pair_moves_the_joint_both_ways() {
    let p = valve(1, &[]);
    let pair = MusclePair::dmsp_20();
    let lim = pair.stop().hi;
    let mut sys = Actuated::new(&[p.clone(), p], Actuator::MusclePair(pair)).unwrap();
    let flex = run(&mut sys, &[10.0, 0.0], 1500);
    let j = flex.last().unwrap().joint.unwrap();
    assert!(j.position > 0.5 * lim, "flexor: {j:?} (limit {lim})");
    let ext = run(&mut sys, &[0.0, 10.0], 1500);
    let j = ext.last().unwrap().joint.unwrap();
    assert!(j.position < -0.5 * lim, "extensor: {j:?}");
    let o = ext.last().unwrap();
    assert!(o.valves[1].pressure_a > o.valves[0].pressure_a + 3e5);
}

/// The chamber check runs at the smallest volume: a cylinder with 0.5 cm^3 dead volumes is
/// rejected at 1 kHz x 10 substeps though the same valve with its fixed 105 cm^3 is fine.
#[test]
fn stability_is_checked_at_the_smallest_volume() {
    let p = valve(2, &[]);
    assert!(Valve::new(p.clone()).is_ok());
    let c = Cylinder {
        dead_volume_a: 0.5e-6,
        dead_volume_b: 0.5e-6,
        ..Cylinder::dsnu_25()
    };
    let e = Actuated::new(std::slice::from_ref(&p), Actuator::Cylinder(c)).unwrap_err();
    assert!(
        matches!(&e, ActuatorError::Config(ConfigError::Unstable(m)) if m.contains("chamber A")),
        "{e}"
    );
    let e = Actuated::new(&[p], Actuator::Cylinder(Cylinder { bore: -1.0, ..c })).unwrap_err();
    assert!(e.to_string().contains("`bore` = -1"), "{e}");
    let e = Actuated::new(
        &[valve(2, &[])],
        Actuator::MusclePair(MusclePair::dmsp_20()),
    )
    .unwrap_err();
    assert!(e.to_string().contains("needs 2 valve(s)"), "{e}");
}

#[test]
fn the_fixed_actuator_is_the_valve_bit_for_bit() {
    let p = valve(2, &["thermo_process=adiabatic"]);
    let mut plain = Valve::new(p.clone()).unwrap();
    let mut sys = Actuated::new(&[p], Actuator::Fixed).unwrap();
    for (u, ticks) in [(8.0, 200), (2.0, 200)] {
        plain.command(u);
        sys.command(0, u);
        for _ in 0..ticks {
            let (a, b) = (plain.step(), sys.step());
            assert_eq!(format!("{a:?}"), format!("{:?}", b.valves[0]));
            assert!(b.joint.is_none());
        }
    }
    assert_eq!(ThermoProcess::Adiabatic, plain.params().thermo_process);
}

/// One DMSP-20 on port A lifting its load: with the valve open it settles where the
/// Tondu-Lopez tension at the supply pressure equals the load, inside the stroke.
#[test]
fn a_muscle_lifts_its_load_to_the_force_balance() {
    let p = valve(1, &[]);
    let m = MuscleLoad::dmsp_20();
    let mut sys = Actuated::new(std::slice::from_ref(&p), Actuator::Muscle(m)).unwrap();
    let last = *run(&mut sys, &[10.0], 3000).last().unwrap();
    let j = last.joint.unwrap();
    let eps = j.position / m.muscle.length;
    assert!(eps > 0.05 && eps < 0.24, "contraction {eps}");
    assert!(j.velocity.abs() < 1e-6, "{j:?}");
    let pa = last.valves[0].pressure_a;
    assert!((pa / p.supply_pressure - 1.0).abs() < 1e-3, "{pa}");
    let tension = m.muscle.force(pa, eps);
    assert!(
        (tension - m.load_force).abs() < 1e-3,
        "{tension} N vs {} N",
        m.load_force
    );
    assert!((j.effort - tension).abs() < 1e-9);
}

/// The same muscle against a return spring (100 N at its nominal length, 5 N/mm): it settles
/// where its tension equals the spring's force at that contraction, F_load + k z (292 N at
/// 38.3 mm), short of where the constant 100 N alone would let it go (45.8 mm).
#[test]
fn a_muscle_against_a_spring_rests_where_its_tension_equals_the_springs_force() {
    let p = valve(1, &[]);
    let rest = |m: MuscleLoad| {
        let mut sys = Actuated::new(std::slice::from_ref(&p), Actuator::Muscle(m)).unwrap();
        *run(&mut sys, &[10.0], 3000).last().unwrap()
    };
    let constant = MuscleLoad {
        load_force: 100.0,
        ..MuscleLoad::dmsp_20()
    };
    let spring = MuscleLoad {
        load_stiffness: 5000.0,
        ..constant
    };
    let (free, held) = (rest(constant).joint.unwrap(), rest(spring));
    let j = held.joint.unwrap();
    assert!(j.velocity.abs() < 1e-6, "{j:?}");
    let tension = spring
        .muscle
        .force(held.valves[0].pressure_a, j.position / 0.2);
    let load = 100.0 + 5000.0 * j.position;
    assert!((tension - load).abs() < 1e-3, "{tension} N vs {load} N");
    assert!(
        load > 250.0 && j.position < free.position - 0.005,
        "{j:?} {free:?}"
    );
    assert!((spring.load(j.position) - load).abs() < 1e-12);
}

/// The closed centre leaks (docs/actuators.md, "At rest"): at 5 V with no other command the
/// default valve fills its 100 cm^3 chamber A from the supply to 561 kPa in about 22 s, a
/// DSNU-25 with no load creeps out at 3.4 mm/s, onto its stop after about 20 s, and a DMSP-20
/// under 200 N contracts to 39.5 mm.
#[test]
fn at_the_closed_centre_the_leakage_fills_chamber_a_and_the_cylinder_creeps_out() {
    let mut p = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    let mut fixed = Valve::new(p.clone()).unwrap();
    fixed.command(5.0);
    let pressure: Vec<f64> = (0..30_000).map(|_| fixed.step().pressure_a).collect();
    let kpa = |tick: usize| pressure[tick - 1] / 1e3;
    assert!(
        (185.0..195.0).contains(&kpa(1_000)),
        "{} kPa after 1 s",
        kpa(1_000)
    );
    assert!(
        (418.0..426.0).contains(&kpa(5_000)),
        "{} kPa after 5 s",
        kpa(5_000)
    );
    assert!(
        (kpa(22_000) - 561.0).abs() < 1.0,
        "{} kPa after 22 s",
        kpa(22_000)
    );
    assert!(
        (kpa(30_000) - 561.0).abs() < 0.5,
        "{} kPa after 30 s",
        kpa(30_000)
    );

    p.chambers = 2;
    p.substeps = 10;
    let mut cylinder = Actuated::new(&[p], Actuator::Cylinder(Cylinder::dsnu_25())).unwrap();
    let at = |o: &[ActuatedOutput], tick: usize| o[tick - 1].joint.unwrap();
    let out = run(&mut cylinder, &[5.0], 22_000);
    let creep = at(&out, 10_000).velocity;
    assert!((creep - 3.4e-3).abs() < 0.1e-3, "{creep} m/s at 10 s");
    assert!(at(&out, 15_000).position < 0.09 && at(&out, 22_000).position > 0.0999);

    // A DMSP-20 under its 200 N contracts as its chamber fills: 39.5 mm after 20 s.
    let mut p = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    p.chambers = 1;
    let mut muscle = Actuated::new(&[p], Actuator::Muscle(MuscleLoad::dmsp_20())).unwrap();
    let out = run(&mut muscle, &[5.0], 20_000);
    let z = at(&out, 20_000).position;
    assert!((z - 0.0394).abs() < 0.3e-3, "{z} m after 20 s");
}
