//! The GPU engine against its CPU twins and the f64 reference, on every software backend (`common::gpu_kinds`):
//! stage twins exactly, the WGSL contact law against the Rust one, one-step forces on a dense packing, a long
//! pour-and-settle statistically, determinism, and the contact-list overflow replay.
use crate::common;
use common::{Kind, gpu_kinds, load};
use wgdem::Vec3;
use wgdem::cpu::CpuEngine;
use wgdem::engine::Engine;
use wgdem::gpu::{GpuContext, GpuEngine};
use wgdem::scene::Scene;
use wgdem::scene::generate::{SizeDistribution, Stream};

fn context(kind: Kind) -> GpuContext {
    match kind {
        Kind::Gpu(b) => GpuContext::with_backends(b).unwrap_or_else(|e| panic!("{e}")),
        Kind::Cpu => unreachable!(),
    }
}

/// A scene whose spheres are replaced by a dense jittered lattice (overlaps of about 1-5 %), random velocities
/// and spins, `offset` added to every position.
fn dense_packing(n_side: [usize; 3], ratio: f64, friction: f64, offset: f64) -> Scene {
    let tmp = tempfile::tempdir().unwrap();
    let mut scene = load(
        tmp.path(),
        "scenes/checks/cloud_elastic.toml",
        &[
            ("materials[0].friction", toml::Value::Float(friction)),
            ("materials[0].restitution", toml::Value::Float(0.5)),
        ],
    );
    let r = 1.0e-3;
    let sizes = SizeDistribution::Uniform(r / ratio, r);
    let mut rng = Stream::new(42);
    let mut spheres = Vec::new();
    let template = scene.spheres[0].clone();
    let count = n_side[0] * n_side[1] * n_side[2];
    // Polydisperse: random centres in a cube dense enough for several contacts per sphere.
    let side = (count as f64).cbrt() * 1.1 * r;
    for k in 0..n_side[2] {
        for j in 0..n_side[1] {
            for i in 0..n_side[0] {
                let radius = if ratio == 1.0 {
                    r * (0.99 + 0.02 * rng.next_f64())
                } else {
                    sizes.draw(&mut rng)
                };
                let p = if ratio == 1.0 {
                    // Spacing 1.94 r: neighbours of radius ~r overlap by about 3 %, jitter spreads it to 1-5 %.
                    Vec3::new(i as f64, j as f64, k as f64) * (1.94 * r)
                        + Vec3::from_fn(|_, _| 0.01 * r * (2.0 * rng.next_f64() - 1.0))
                } else {
                    Vec3::from_fn(|_, _| side * rng.next_f64())
                };
                let mass = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
                spheres.push(wgdem::scene::SphereInit {
                    position: p + Vec3::repeat(offset),
                    velocity: Vec3::from_fn(|_, _| 0.05 * (2.0 * rng.next_f64() - 1.0)),
                    spin: Vec3::from_fn(|_, _| 50.0 * (2.0 * rng.next_f64() - 1.0)),
                    radius,
                    mass,
                    inertial_mass: mass,
                    inertia: 0.4 * mass * radius * radius,
                    ..template.clone()
                });
            }
        }
    }
    scene.spheres = spheres;
    scene.domain = wgdem::scene::Domain::around(
        &scene.spheres,
        &scene.walls,
        scene.gravity,
        scene.steps as f64 * scene.dt,
    );
    scene
}

/// Hash (cell of each sphere, cell starts, sorted order) equals its CPU twin exactly; each sphere's contact list
/// equals the reference broad phase (pairs within r_i + r_j + skin) as a set, on packings with size ratios 1:1, 1:10
/// and 1:50 (the wide ones with lists longer than `contacts_fill` stages in registers). Pairs within f32 rounding
/// of touching (|gap| < 1e-6 of the reach) may differ and are counted.
#[test]
fn stage_twins_match_exactly() {
    for kind in gpu_kinds() {
        for (ratio, sides) in [
            (1.0, [16, 16, 16]),
            (10.0, [20, 20, 10]),
            (50.0, [20, 20, 10]),
        ] {
            let scene = dense_packing(sides, ratio, 0.3, 0.0);
            let mut gpu = GpuEngine::new(&scene, context(kind)).unwrap();
            gpu.step_one().unwrap();
            let out = gpu.read_lists().unwrap();
            let (cell_of, start, sorted, keys, offsets, partners) = (
                out.cell_of,
                out.cell_start,
                out.sorted,
                out.keys,
                out.offsets,
                out.partners,
            );
            let hi: Vec<[f32; 3]> = scene
                .spheres
                .iter()
                .map(|s| [0, 1, 2].map(|k| s.position[k] as f32))
                .collect();
            let hashed = wgdem::gpu::hash::twin(&hi, gpu.params());
            // The device keeps no cell per sphere after the hash (its words hold the keys): the cells read back
            // are those the host derives from the order and the starts (`hash::cells_from_sorted`).
            assert_eq!(cell_of, hashed.cell_of, "cell of each sphere");
            assert_eq!(start, hashed.cell_start, "cell starts");
            assert_eq!(sorted, hashed.sorted, "sorted order");
            assert_eq!(keys, hashed.keys, "search keys");

            let positions: Vec<Vec3> = scene.spheres.iter().map(|s| s.position).collect();
            let radii: Vec<f64> = scene
                .spheres
                .iter()
                .map(|s| (s.radius as f32) as f64)
                .collect();
            // The lists hold the pairs within the Verlet skin too.
            let skin = gpu.params().skin as f64;
            assert!(skin > 0.0, "the scene's default skin");
            let twin = wgdem::gpu::contacts::twin(&positions, &radii, skin);
            let mut borderline = 0;
            let mut total = 0;
            let mut longest = 0;
            for i in 0..positions.len() {
                let gpu_list = &partners[offsets[i] as usize..offsets[i + 1] as usize];
                longest = longest.max(gpu_list.len());
                assert!(
                    gpu_list.windows(2).all(|w| w[0] < w[1]),
                    "list of {i} sorted by partner"
                );
                total += gpu_list.len();
                if gpu_list != twin[i].as_slice() {
                    for j in gpu_list
                        .iter()
                        .filter(|j| !twin[i].contains(j))
                        .chain(twin[i].iter().filter(|j| !gpu_list.contains(j)))
                    {
                        let reach = radii[i] + radii[*j as usize] + skin;
                        let gap = (positions[i] - positions[*j as usize]).norm() - reach;
                        assert!(
                            gap.abs() < 1e-6 * reach,
                            "sphere {i}: partner {j} differs with gap {gap:e}"
                        );
                        borderline += 1;
                    }
                }
            }
            eprintln!(
                "ratio 1:{ratio}: {} spheres, {total} list entries, {borderline} borderline, longest list \
                 {longest}",
                positions.len()
            );
            assert!(total > 4 * positions.len(), "a dense packing");
            // Lists longer than a thread keeps in registers are searched again into the entries: the wide
            // ratios have them, the monodisperse packing not.
            let staged = wgdem::gpu::traffic::STAGED as usize;
            assert_eq!(longest > staged, ratio > 1.0, "longest list {longest}");
        }
    }
}

/// The WGSL contact law (shaders/shared/contact.wgsl via the probe kernel) against `physics::contact_force`, for
/// linear and Hertz laws with and without clipping, sticking and sliding: within 2e-5 of each output's scale.
#[test]
fn wgsl_contact_law_matches_rust() {
    use wgdem::gpu::kernel::{Slot, Stage};
    use wgdem::gpu::layout::{GpuLaw, GpuProbeInput, GpuProbeOutput};
    use wgdem::physics::contact::{ContactGeometry, ContactState, contact_force};
    use wgdem::physics::material::{ContactModel, PairLaw};
    use wgpu::util::DeviceExt;
    for kind in gpu_kinds() {
        for hertz in [false, true] {
            let ctx = context(kind);
            let dev = &ctx.device;
            let model = if hertz {
                ContactModel::HertzMindlin {
                    e_star: 3.0e9,
                    g_star: 1.2e9,
                }
            } else {
                ContactModel::Linear {
                    kn: 1.0e5,
                    ks: 4.0e4,
                }
            };
            let laws: Vec<PairLaw> = [
                (0.5, 0.2, 0.1, false),
                (0.3, 0.6, 0.0, true),
                (0.0, 0.0, 0.0, false),
            ]
            .iter()
            .map(|&(mu, zn, zs, clip)| PairLaw {
                model,
                friction: mu,
                rolling_friction: 0.0,
                damping_ratio_normal: zn,
                damping_ratio_shear: zs,
                clip_attractive: clip,
            })
            .collect();
            let gpu_laws: Vec<GpuLaw> = laws.iter().map(GpuLaw::from).collect();
            let mut rng = Stream::new(7);
            let mut u = || 2.0 * rng.next_f64() - 1.0;
            let inputs: Vec<GpuProbeInput> = (0..600)
                .map(|k| {
                    let n = Vec3::new(u(), u(), u()).normalize();
                    let shear = Vec3::new(u(), u(), u()) * if k % 3 == 0 { 0.0 } else { 0.5 };
                    GpuProbeInput {
                        normal_overlap: [
                            n.x as f32,
                            n.y as f32,
                            n.z as f32,
                            (1e-5 * (1.0 + u())) as f32 + 1e-7,
                        ],
                        velocity_twist: [u() as f32, u() as f32, u() as f32, (0.01 * u()) as f32],
                        shear: [shear.x as f32, shear.y as f32, shear.z as f32, 0.0],
                        misc: [5e-4, 1e-5, 1e-6, (k % laws.len()) as f32],
                    }
                })
                .collect();
            let stage = Stage::new(
                dev,
                "contact_law_probe",
                &[
                    ("laws", Slot::Read),
                    ("inputs", Slot::Read),
                    ("outputs", Slot::ReadWrite),
                ],
                &[("contact_law_probe", 64)],
                &[("HERTZ", if hertz { 1.0 } else { 0.0 })],
            )
            .unwrap();
            let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
            let lb = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents: bytemuck::cast_slice(&gpu_laws),
                usage,
            });
            let ib = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents: bytemuck::cast_slice(&inputs),
                usage,
            });
            let size = (inputs.len() * std::mem::size_of::<GpuProbeOutput>()) as u64;
            let ob = dev.create_buffer(&wgpu::BufferDescriptor {
                label: None,
                size,
                usage,
                mapped_at_creation: false,
            });
            let rb = dev.create_buffer(&wgpu::BufferDescriptor {
                label: None,
                size,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let group = stage.bind(dev, &[("laws", &lb), ("inputs", &ib), ("outputs", &ob)]);
            let mut enc = dev.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                stage.dispatch(&mut pass, "contact_law_probe", &group, inputs.len() as u32);
            }
            enc.copy_buffer_to_buffer(&ob, 0, &rb, 0, size);
            ctx.queue.submit([enc.finish()]);
            rb.map_async(wgpu::MapMode::Read, .., |r| r.unwrap());
            dev.poll(wgpu::PollType::wait_indefinitely()).unwrap();
            let out: Vec<GpuProbeOutput> =
                bytemuck::cast_slice(&rb.get_mapped_range(..).unwrap()).to_vec();
            let (mut sliding, mut sticking) = (0, 0);
            for (c, o) in inputs.iter().zip(&out) {
                let v = |a: [f32; 4]| Vec3::new(a[0] as f64, a[1] as f64, a[2] as f64);
                let geo = ContactGeometry {
                    normal: v(c.normal_overlap),
                    overlap: c.normal_overlap[3] as f64,
                    relative_velocity: v(c.velocity_twist),
                    twist: c.velocity_twist[3] as f64,
                    r_star: c.misc[0] as f64,
                    m_star: c.misc[1] as f64,
                };
                let mut state = ContactState { shear: v(c.shear) };
                let r = contact_force(
                    &laws[c.misc[3] as usize],
                    &geo,
                    &mut state,
                    c.misc[2] as f64,
                );
                let scale = r.force_on_j.norm().max(r.normal_force.abs()).max(1e-12);
                let close = |a: Vec3, b: Vec3| (a - b).norm() <= 2e-5 * scale;
                assert!(
                    close(v(o.force), r.force_on_j),
                    "hertz {hertz}: force {:?} vs {}",
                    o.force,
                    r.force_on_j
                );
                assert!(
                    (o.force[3] as f64 - r.normal_force).abs() <= 2e-5 * scale,
                    "normal force"
                );
                assert!(close(v(o.viscous), r.viscous_force), "viscous force");
                assert!(close(v(o.shear), state.shear), "history");
                assert!(
                    (o.viscous[3] as f64 - r.strain_energy).abs()
                        <= 2e-5 * r.strain_energy.abs().max(1e-18) + 1e-18,
                    "strain energy"
                );
                assert_eq!(o.extra[1] > 0.5, r.sliding, "sliding flag");
                if r.sliding {
                    sliding += 1
                } else {
                    sticking += 1
                }
            }
            assert!(
                sliding > 50 && sticking > 50,
                "both regimes: {sliding} sliding, {sticking} sticking"
            );
        }
    }
}

/// Rolling resistance (mu_r = 0.05, a second history row per contact) on the dense frictional packing: per-sphere
/// torques and forces of the GPU after 20 steps within 1e-3 of the largest against the reference, as without it;
/// the torques differ from the same packing without rolling resistance by far more than that (the moments act).
#[test]
fn rolling_resistance_matches_the_reference() {
    for kind in gpu_kinds() {
        let plain = dense_packing([12, 12, 12], 1.0, 0.3, 0.0);
        let mut materials = plain.materials.clone();
        materials[0].rolling_friction = 0.05;
        let scene = plain.with_materials(materials);
        assert!(scene.has_rolling_resistance());
        let mut cpu = CpuEngine::new(&scene);
        let mut without = CpuEngine::new(&plain);
        let mut gpu = GpuEngine::new(&scene, context(kind)).unwrap();
        assert!(gpu.features.rolling);
        // Without rolling resistance the second history rows are not allocated.
        let lean = GpuEngine::new(&plain, context(kind)).unwrap();
        assert!(!lean.features.rolling);
        assert!(lean.memory_bytes() < gpu.memory_bytes());
        for _ in 0..20 {
            without.advance().unwrap();
        }
        without.step_one().unwrap();
        let (ferr, terr) = common::forces_after(&mut cpu, &mut gpu, 20);
        let effect = common::worst_relative(&without.spheres.torque, &cpu.spheres.torque);
        eprintln!(
            "{kind:?} rolling resistance: force error {ferr:.2e}, torque {terr:.2e} of the largest; without it the torques differ by {effect:.2e}"
        );
        assert!(
            ferr < 1e-3 && terr < 1e-3,
            "force {ferr:e}, torque {terr:e}"
        );
        assert!(
            effect > 0.05,
            "rolling resistance changes the torques: {effect:e}"
        );
    }
}

/// The f64 kernels (adapters with SHADER_F64: lavapipe) against the f64 reference: after 20 steps of a dense
/// frictional packing, per-sphere forces and torques within 1e-9 of the largest; 10 km from the origin, against
/// the reference at the origin, within 1e-7 (the f64 rounding of the initial positions there); positions within
/// 1e-12 m (plus the rounding of the read-back sum, 2 ulp of the offset); velocities after 200 steps within the same bounds. Adapters without it
/// (llvmpipe over GL) refuse the f64 engine with an error that says so.
#[test]
fn f64_kernels_match_the_reference() {
    use wgdem::gpu::shader::Precision;
    for kind in gpu_kinds() {
        let ctx = context(kind);
        if !ctx.has_f64() {
            let scene = dense_packing([4, 4, 4], 1.0, 0.3, 0.0);
            let msg = match GpuEngine::with_precision(&scene, ctx, Precision::F64) {
                Ok(_) => panic!("{kind:?}: an f64 engine without SHADER_F64"),
                Err(e) => e.to_string(),
            };
            assert!(
                msg.contains("SHADER_F64") && msg.contains("--precision f32"),
                "{msg}"
            );
            eprintln!("{kind:?}: no SHADER_F64, refused: {msg}");
            continue;
        }
        drop(ctx);
        for offset in [0.0, 1.0e4] {
            // The reference runs at the origin, where its positions are exact to 1e-19 m: far out, the f64
            // kernels should keep that accuracy (their hi + lo positions), not the rounding of plain f64 there.
            let scene = dense_packing([12, 12, 12], 1.0, 0.3, offset);
            let mut cpu = CpuEngine::new(&dense_packing([12, 12, 12], 1.0, 0.3, 0.0));
            let mut gpu = GpuEngine::with_precision(&scene, context(kind), Precision::F64).unwrap();
            let (ferr, terr) = common::forces_after(&mut cpu, &mut gpu, 20);
            let obs = Engine::observe(&mut gpu, true).unwrap();
            let perr = obs
                .spheres
                .iter()
                .zip(&cpu.spheres.position)
                .map(|(g, c)| (g.position - Vec3::repeat(offset) - c).norm())
                .fold(0.0, f64::max);
            eprintln!(
                "{kind:?} f64 at {offset} m: {} spheres: force error {ferr:.2e}, torque {terr:.2e} of the largest, position {perr:.2e} m",
                scene.spheres.len()
            );
            // 10 km out the initial positions are f64 roundings of origin + offset (9e-13 m, 3e-8 of the 3e-5 m
            // overlaps); after that the hi + lo positions lose nothing more.
            let tol = if offset == 0.0 { 1e-9 } else { 1e-7 };
            assert!(ferr < tol && terr < tol, "force {ferr:e}, torque {terr:e}");
            // (Read back as one f64, hi + lo is itself rounded to ulp(offset).)
            assert!(
                perr < 1e-12 + 4.0 * f64::EPSILON * offset,
                "position {perr:e} m"
            );
            Engine::step_two(&mut gpu);
            cpu.step_two();
            for _ in 0..179 {
                cpu.advance().unwrap();
                Engine::step_one(&mut gpu).unwrap();
                Engine::step_two(&mut gpu);
            }
            cpu.step_one().unwrap();
            Engine::step_one(&mut gpu).unwrap();
            let obs = Engine::observe(&mut gpu, true).unwrap();
            let cpu_obs = cpu.observe(true).unwrap();
            let vmax = cpu_obs
                .spheres
                .iter()
                .map(|r| r.velocity.norm())
                .fold(0.0, f64::max);
            let verr = obs
                .spheres
                .iter()
                .zip(&cpu_obs.spheres)
                .map(|(g, c)| (g.velocity - c.velocity).norm())
                .fold(0.0, f64::max)
                / vmax;
            eprintln!(
                "{kind:?} f64 at {offset} m: velocity error after 200 steps {verr:.2e} of the largest"
            );
            assert!(verr < tol, "velocity {verr:e}");
        }
    }
}

/// Per-sphere force and torque of the GPU after 20 steps from the same state (so that tangential history is
/// established), against the f64 reference: within 1e-3 of the largest force (and torque), on a 10,648-sphere dense
/// packing with friction where contacts both stick and slide; and again 1 km from the origin, where double-f32
/// positions keep the same accuracy.
#[test]
fn one_step_forces_match_the_reference() {
    for kind in gpu_kinds() {
        for offset in [0.0, 1.0e3] {
            let scene = dense_packing([22, 22, 22], 1.0, 0.02, offset);
            let mut cpu = CpuEngine::new(&scene);
            let mut gpu = GpuEngine::new(&scene, context(kind)).unwrap();
            let (ferr, terr) = common::forces_after(&mut cpu, &mut gpu, 20);
            let sliding = cpu.contact_pairs().filter(|c| c.4).count();
            let total = cpu.contact_pairs().count();
            eprintln!(
                "{kind:?} offset {offset} m: {} spheres, {total} contacts ({sliding} sliding): worst force error {ferr:.2e}, torque {terr:.2e} of the largest",
                scene.spheres.len()
            );
            assert!(
                sliding * 10 > total && sliding * 10 < 9 * total,
                "a mix of sticking and sliding: {sliding} of {total}"
            );
            assert!(
                ferr < 1e-3 && terr < 1e-3,
                "force error {ferr:e}, torque error {terr:e}"
            );
        }
    }
}

/// Packing fraction of the lower half of the bed, and mean coordination, from a final snapshot.
fn bed_measures(r: &common::Run, area: f64) -> (f64, f64) {
    let s = r.final_snapshot();
    let (z, rad, coord) = (s.col("z"), s.col("radius"), s.col("coordination"));
    let top = z.iter().zip(&rad).map(|(z, r)| z + r).fold(0.0, f64::max);
    let cut = 0.5 * top;
    let solid: f64 = z
        .iter()
        .zip(&rad)
        .filter(|(z, _)| **z < cut)
        .map(|(_, r)| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
        .sum();
    (
        solid / (area * cut),
        coord.iter().sum::<f64>() / coord.len() as f64,
    )
}

/// 5,000 spheres pour and settle: the GPU's final packing fraction is within 1 % and its mean coordination within
/// 2 % of the CPU run's, and its kinetic energy stays within 10 % of the CPU's peak at every output.
#[test]
fn long_run_settles_like_the_reference() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = load(tmp.path(), "scenes/checks/settle_5k.toml", &[]);
    let cpu = common::run_on(&scene, Kind::Cpu);
    let area = 0.048 * 0.06;
    let (phi_c, z_c) = bed_measures(&cpu, area);
    let ke_c = cpu.series("kinetic_energy");
    let peak = ke_c.iter().cloned().fold(0.0, f64::max);
    for kind in gpu_kinds() {
        let gpu = common::run_on(&scene, kind);
        let (phi_g, z_g) = bed_measures(&gpu, area);
        let ke_g = gpu.series("kinetic_energy");
        let band = ke_c
            .iter()
            .zip(&ke_g)
            .map(|(c, g)| (c - g).abs())
            .fold(0.0, f64::max)
            / peak;
        eprintln!(
            "{}: packing {phi_g:.4} vs {phi_c:.4}, coordination {z_g:.3} vs {z_c:.3}, KE band {band:.3e} of the peak",
            gpu.label
        );
        assert!(
            (phi_g - phi_c).abs() < 0.01 * phi_c,
            "packing fraction {phi_g} vs {phi_c}"
        );
        assert!(
            (z_g - z_c).abs() < 0.02 * z_c,
            "coordination {z_g} vs {z_c}"
        );
        assert!(
            band < 0.1,
            "kinetic energy history off by {band} of the peak"
        );
    }
}

/// Two GPU runs of one scene on one adapter end in bitwise-identical states; a run that starts with a contact-list
/// capacity far too small overflows, is replayed with larger lists, and ends identical too.
#[test]
fn gpu_runs_are_deterministic_and_survive_overflow() {
    let scene = dense_packing([10, 10, 10], 1.0, 0.3, 0.0);
    const STEPS: usize = 513;
    for kind in gpu_kinds() {
        let run = |capacity: Option<u32>| {
            let mut e = GpuEngine::with_capacity(&scene, context(kind), capacity).unwrap();
            for _ in 0..STEPS {
                Engine::step_one(&mut e).unwrap();
                Engine::step_two(&mut e);
            }
            Engine::step_one(&mut e).unwrap();
            let obs = e.observe(true).unwrap();
            (obs.spheres, e.replays)
        };
        let (a, _) = run(None);
        let (b, _) = run(None);
        let (c, replays) = run(Some(8));
        assert!(a == b, "two runs differ");
        assert!(replays > 0, "the small capacity must have overflowed");
        assert!(a == c, "the replayed run differs");
    }
}

/// An overflow after a resume at an odd step, when the list half a step writes is the other one: a settling bed
/// checkpointed at step 501 (its lists sized for the contacts so far) is resumed, overflows as more contacts form
/// (the device freezes there), is caught by an observation 401 steps later, is redone from the frozen step with
/// larger lists, and ends bitwise identical to an uninterrupted run with ample lists. (The list build is frozen too,
/// so the redone step carries its history from the lists it started with.)
#[test]
fn gpu_overflow_replays_from_an_odd_step() {
    let scene = wgdem::cli::bench::scene(2000).unwrap();
    const STEPS: usize = 1000;
    const RESUME: usize = 501;
    const SEEN: usize = RESUME + 401;
    for kind in gpu_kinds() {
        let steps = |e: &mut GpuEngine, k: usize| {
            for _ in 0..k {
                Engine::step_one(e).unwrap();
                Engine::step_two(e);
            }
        };
        let observe = |e: &mut GpuEngine| {
            Engine::step_one(e).unwrap();
            let o = e.observe(true).unwrap();
            (o.spheres, o.stats.contacts)
        };
        let mut first = GpuEngine::with_capacity(&scene, context(kind), Some(64)).unwrap();
        steps(&mut first, RESUME);
        let state = first.save_state().unwrap();
        let mut resumed = GpuEngine::with_capacity(&scene, context(kind), Some(64)).unwrap();
        resumed.restore_state(&state).unwrap();
        let replays_before = resumed.replays;
        steps(&mut resumed, SEEN - RESUME);
        let (_, seen) = observe(&mut resumed);
        let replays = resumed.replays - replays_before;
        Engine::step_two(&mut resumed);
        steps(&mut resumed, STEPS - SEEN - 1);
        let mut straight = GpuEngine::new(&scene, context(kind)).unwrap();
        steps(&mut straight, SEEN);
        observe(&mut straight);
        Engine::step_two(&mut straight);
        steps(&mut straight, STEPS - SEEN - 1);
        let (a, contacts) = observe(&mut straight);
        let (b, _) = observe(&mut resumed);
        eprintln!(
            "{kind:?}: capacity {} at the checkpoint, {seen} contacts and {replays} replays at step {SEEN}, \
             {contacts} at the end",
            state_capacity(&state)
        );
        assert!(
            replays > 0,
            "no overflow between the checkpoint and step {SEEN}"
        );
        assert!(a == b, "the run replayed from an odd step differs");
    }
}

/// An overflow freezes every stage until the host has grown the lists: a bonded lattice (parallel bonds, its
/// spheres spun so that the bonds shear from the start) and two clumps on it, pressed together by a gravity of 1e4 m/s^2, under a servo lid, with lists of 8 entries that
/// overflow in the first steps; the device then runs frozen until the check 512 steps later (no kernel may move a sphere,
/// a bond, a clump or the servo wall meanwhile), is redone from the frozen step with larger lists and ends bitwise
/// identical to a run with ample lists — spheres, walls and bond count.
#[test]
fn an_overflow_freezes_bonds_clumps_and_servo_too() {
    let (_dir, scene) = common::scene_text(
        r#"
[simulation]
steps = 700
dt = 2.0e-7
gravity = [0.0, 0.0, -1.0e4]

[[materials]]
name = "rock"
density = 2600.0
model = "linear"
kn = 1.0e4
ks = 4.0e3
friction = 0.5
restitution = 0.5

[[particles.lattice]]
origin = [0.003, 0.003, 0.001]
counts = [3, 3, 3]
spacing = 2.0e-3
radius = 1.0e-3
material = "rock"
spin = [30.0, 0.0, 0.0]

[[bonds]]
kind = "parallel"
gap = 1.0e-6
normal_stiffness = 1.0e12
shear_stiffness = 4.0e11
tensile_strength = 3.0e5
shear_strength = 6.0e5

[[clumps]]
name = "stone"
material = "rock"
spheres = [[0.0, 0.0, 0.0, 0.0012], [0.0015, 0.0, 0.0, 0.001]]

[[particles.clump_lattice]]
template = "stone"
origin = [0.004, 0.005, 0.0072]
counts = [2, 1, 1]
spacing = 0.004
random_orientation = true
seed = 5

[[walls.box]]
min = [0.0, 0.0, 0.0]
max = [0.012, 0.012, 0.011]
material = "rock"

[[walls.box.servo]]
faces = ["+z"]
stress = 50.0
max_velocity = 0.5

[output]
every = 100000
formats = []
"#,
    );
    assert!(!scene.bonds.is_empty() && !scene.clumps.is_empty());
    for kind in gpu_kinds() {
        let run = |capacity: Option<u32>| {
            let mut e = GpuEngine::with_capacity(&scene, context(kind), capacity).unwrap();
            for _ in 0..scene.steps {
                Engine::step_one(&mut e).unwrap();
                Engine::step_two(&mut e);
            }
            Engine::step_one(&mut e).unwrap();
            let o = e.observe(true).unwrap();
            let walls: Vec<[f64; 3]> = o.walls.iter().map(|w| w.point.into()).collect();
            (o.spheres, walls, o.stats.bonds, o.stats.contacts, e.replays)
        };
        let (a, walls_a, bonds_a, contacts, _) = run(None);
        let (b, walls_b, bonds_b, _, replays) = run(Some(8));
        eprintln!(
            "{kind:?}: {bonds_a} bonds, {contacts} contacts at step {}, {replays} replays; walls at {walls_a:?}",
            scene.steps
        );
        assert!(replays > 0, "8 entries must have overflowed");
        assert!(contacts > 8);
        assert!(
            bonds_a > 0 && bonds_a == bonds_b,
            "bonds {bonds_a} against {bonds_b}"
        );
        assert!(walls_a == walls_b, "the servo wall moved while frozen");
        assert!(a == b, "the redone run differs");
    }
}

/// The Verlet skin changes when the lists are built, never the result: with the scene's skin (0.1 d) the lists are
/// built at a few steps and reused at the others, and every sphere ends bitwise where it ends with no skin (lists
/// built every step) — because a list holds every pair that may touch before the next build, `forces` skips the
/// entries not touching (their history zeroed) and a list is sorted by partner whatever the step it was built at.
/// Two scenes: 1,000 spheres of the benchmark bed settling for 1,200 steps with friction and rolling resistance
/// (contacts made and lost within a list's life), and the shaken lattice held by contact bonds that break (each
/// break asks for a build, since a glued pair is not listed).
#[test]
fn the_skin_changes_when_lists_are_built_never_the_results() {
    let bed = wgdem::cli::bench::scene_text(wgdem::cli::bench::lattice_for(1000), 1200).replace(
        "friction = 0.5\n",
        "friction = 0.5\nrolling_friction = 0.1\n",
    );
    let lattice = common::BONDED_LATTICE
        .replace("steps = 50", "steps = 400")
        .replace(
            "LAW",
            "kind = \"contact\"\ntensile_strength = 3.0e-3\nshear_strength = 3.0e-3",
        );
    let (_a, bed) = common::scene_text(&bed);
    let (_b, mut lattice) = common::scene_text(&lattice);
    let mut rng = wgdem::scene::generate::Stream::new(5);
    for s in &mut lattice.spheres {
        s.velocity = Vec3::from_fn(|_, _| 0.5 * (2.0 * rng.next_f64() - 1.0));
    }
    assert!(bed.has_rolling_resistance() && bed.skin > 0.0 && lattice.skin > 0.0);
    for kind in gpu_kinds() {
        for (name, scene) in [("bed", &bed), ("lattice", &lattice)] {
            let run = |skin: f64| {
                let mut s = scene.clone();
                s.skin = skin;
                let mut e = GpuEngine::new(&s, context(kind)).unwrap();
                for _ in 0..s.steps {
                    Engine::step_one(&mut e).unwrap();
                    Engine::step_two(&mut e);
                }
                Engine::step_one(&mut e).unwrap();
                let o = e.observe(true).unwrap();
                let builds = Engine::neighbour_builds(&e);
                (o.spheres, o.stats.contacts, o.stats.broken_bonds, builds)
            };
            let (a, contacts, broken, builds) = run(scene.skin);
            let (b, contacts_b, broken_b, builds_b) = run(0.0);
            eprintln!(
                "{kind:?} {name}: {contacts} contacts, {broken} bonds broken; lists built {builds} times with the \
                 skin, {builds_b} without, in {} steps",
                scene.steps + 1
            );
            assert_eq!(builds_b, scene.steps + 1, "no skin: a build every step");
            assert!(
                builds * 4 < scene.steps,
                "the skin spares most builds: {builds}"
            );
            assert!(contacts > 100 && contacts == contacts_b);
            assert_eq!(broken, broken_b);
            if name == "lattice" {
                assert!(broken > 10, "contact bonds broke: {broken}");
            }
            assert!(
                a == b,
                "{name}: the run with the skin differs from the run without"
            );
        }
    }
}

fn state_capacity(state: &wgdem::engine::EngineState) -> String {
    match state {
        wgdem::engine::EngineState::Gpu(g) => g.capacity.to_string(),
        _ => "-".into(),
    }
}

/// A scene larger than the adapter's storage bindings is refused with the number that fits — never a wgpu
/// validation panic. (Here: the engine planning with a 32,000-byte binding, which holds 2,000 rows, against 1,000
/// spheres with three wall-contact slots each.) So is a sphere within reach of more plane walls at once than the
/// GPU keeps contact slots for (nine planes through one sphere; eight fit).
#[test]
fn too_large_a_scene_is_refused_with_what_fits() {
    for kind in gpu_kinds() {
        let plane = |point: Vec3| wgdem::scene::Wall {
            name: "plane".into(),
            point,
            normal: Vec3::new(0.0, 0.0, 1.0),
            motion: Default::default(),
            material: 0,
            deformable: false,
            bounds: None,
            face: None,
            servo: None,
        };
        let mut scene = dense_packing([10, 10, 10], 1.0, 0.3, 0.0);
        let lowest = scene
            .spheres
            .iter()
            .map(|b| b.position)
            .min_by(|a, b| a.z.total_cmp(&b.z))
            .unwrap();
        scene.walls = vec![plane(Vec3::new(0.0, 0.0, lowest.z - 100.0)); 4];
        let mut ctx = context(kind);
        ctx.limits.max_storage_buffer_binding_size = 2000 * 16;
        let msg = match GpuEngine::new(&scene, ctx) {
            Ok(_) => panic!("must be refused"),
            Err(e) => e.to_string(),
        };
        assert!(msg.contains("3000") && msg.contains("2000"), "{msg}");
        scene.walls = vec![plane(lowest); 9];
        let msg = match GpuEngine::new(&scene, context(kind)) {
            Ok(_) => panic!("must be refused"),
            Err(e) => e.to_string(),
        };
        assert!(
            msg.contains("needs 9") && msg.contains("at most 8"),
            "{msg}"
        );
    }
}

/// Device memory per sphere of the GPU engine on the 5k settle scene (reported, and bounded: 1 kB per sphere;
/// measured 735 B, 1,079 B while the engine kept a device-side copy of the state to replay overflows from).
#[test]
fn memory_per_sphere_is_bounded() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = load(tmp.path(), "scenes/checks/settle_5k.toml", &[]);
    for kind in gpu_kinds() {
        let e = GpuEngine::new(&scene, context(kind)).unwrap();
        let per = e.memory_bytes() as f64 / scene.spheres.len() as f64;
        eprintln!(
            "{kind:?}: {:.0} B of device memory per sphere ({} spheres, 6 walls)",
            per,
            scene.spheres.len()
        );
        assert!(per < 1024.0, "{per} B per sphere");
    }
}

/// The standard bed at 200 x 200 x 60 (2.4e6 spheres) does not fit lavapipe's 128 MiB storage bindings: the engine
/// refuses it before any buffer is made, naming the buffer, the limit and how many spheres fit (before, wgpu's
/// validation failed on the `contacts` bind group: "Buffer binding 6 range 153600000 exceeds
/// max_*_buffer_binding_size limit 134217728"); `wgdem check --backend gpu` says the same without running.
#[test]
fn a_scene_larger_than_the_adapter_allows_is_refused_before_any_buffer() {
    let text = wgdem::cli::bench::scene_text([200, 200, 60], 10);
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("big.toml");
    std::fs::write(&path, &text).unwrap();
    let scene = wgdem::scene::load(&path).unwrap();
    assert_eq!(scene.spheres.len(), 2_400_000);
    for kind in common::gpu_kinds() {
        let Kind::Gpu(b) = kind else { continue };
        let ctx = wgdem::gpu::GpuContext::with_backends(b).unwrap();
        let binding = ctx.limits.max_storage_buffer_binding_size;
        if binding >= 1 << 30 {
            eprintln!("{b:?}: a binding of {binding} B holds this scene");
            continue;
        }
        let errors = ctx.errors.clone();
        let refusal =
            wgdem::gpu::GpuEngine::fits(&scene, &ctx.limits, wgdem::gpu::shader::Precision::F32)
                .unwrap_err()
                .to_string();
        let message = match wgdem::gpu::GpuEngine::new(&scene, ctx) {
            Err(e @ wgdem::gpu::GpuError::TooLarge { .. }) => e.to_string(),
            Err(e) => panic!("{b:?}: not a size refusal: {e}"),
            Ok(_) => panic!("{b:?}: a scene beyond {binding} B a binding was accepted"),
        };
        assert_eq!(
            message, refusal,
            "{b:?}: the check says what the engine says"
        );
        assert!(
            message.contains("2400000")
                && message.contains("fits at most")
                && message.contains(&binding.to_string()),
            "{b:?}: {message}"
        );
        assert!(
            errors.lock().unwrap().is_none(),
            "{b:?}: the device reported an error"
        );
    }
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_wgdem"))
        .args(["check", "--backend", "gpu"])
        .arg(&path)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    if common::gpu_kinds().is_empty() {
        return;
    }
    assert!(!out.status.success(), "check accepted it: {stderr}");
    assert!(
        stderr.contains("big.toml") && stderr.contains("fits at most"),
        "{stderr}"
    );
}
