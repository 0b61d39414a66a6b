#!/usr/bin/env python3
"""Derivation of the wheelie plant (Draisine issue 7, thesis chapter 6 reconstructed).

Run: python3 docs/wheelie/derive.py [--emit sim/src/wheelie/generated.rs]

Bodies: rear wheel W (thin disc), frame F (bicycle without rear wheel; front wheel and
steering locked to it), balancer gimbal B1 (massless ring on the sagittal axis beta2) and
balancer arm B2 (mass m_b, on the roll axis beta carried by the ring).

Coordinates q = (x, y, theta, alpha, psi, phi, beta, beta2):
  x, y    rear contact on the ground (world frame N: X east, Y north, Z up)
  theta   yaw (heading) of the wheel plane, about Z
  alpha   roll of the wheel plane about the heading axis (positive to the right seen from
          behind, as the thesis' Fig. 2.7)
  psi     frame pitch about the rear axle, positive nose up (0 with both wheels down)
  phi     rear wheel spin relative to the wheel plane (x = r*phi when rolling straight)
  beta    balancer roll axis, relative to the gimbal ring, same sense as alpha (thesis' beta)
  beta2   balancer sagittal axis, ring relative to the frame, positive arm forward
Independent speeds u = (theta', alpha', psi', phi', beta', beta2'): the rear wheel rolls
without slipping, x' = r phi' cos(theta), y' = r phi' sin(theta) (exact for a knife-edge
disc: the contact's material velocity is P' - r phi' C.x, see docs/wheelie.md).

The equations are the Lagrange-d'Alembert equations S^T (d/dt dL/dq' - dL/dq - Q) = 0 with
q' = S(q) u. They are generated with Kane's method (which computes exactly this projection)
and cross-checked numerically against the projected Euler-Lagrange equations built from the
Lagrangian T - V below (mass matrix M(q) of all eight coordinates, Christoffel symbols).
"""
import sys
import random
import sympy as sp
import sympy.physics.mechanics as me

me.mechanics_printing = False

q = me.dynamicsymbols('x y theta alpha psi phi beta beta2')
x, y, theta, alpha, psi, phi, beta, beta2 = q
qd = [me.dynamicsymbols(str(s.func) + 'd') for s in q]  # unused names, clarity only
u = me.dynamicsymbols('u_theta u_alpha u_psi u_phi u_beta u_beta2')
u_theta, u_alpha, u_psi, u_phi, u_beta, u_beta2 = u

# Parameters (see sim/src/wheelie/params.rs for values and sources).
r, m_w, I_w, I_wd = sp.symbols('r m_w I_w I_wd', positive=True)
m_f, c_f, h_f, I_fx, I_fy, I_fz = sp.symbols('m_f c_f h_f I_fx I_fy I_fz', positive=True)
a_b, l, m_b, h_b, I_b, I_bz, g = sp.symbols('a_b l m_b h_b I_b I_bz g', positive=True)
F_r, tau_b, tau_b2, tau_s = sp.symbols('F_r tau_b tau_b2 tau_s')
params = [r, m_w, I_w, I_wd, m_f, c_f, h_f, I_fx, I_fy, I_fz, a_b, l, m_b, h_b, I_b, I_bz, g]

N = me.ReferenceFrame('N')
Yf = N.orientnew('Y', 'Axis', [theta, N.z])        # heading frame
C = Yf.orientnew('C', 'Axis', [alpha, Yf.x])       # wheel plane: C.x forward, C.z up in plane
F = C.orientnew('F', 'Axis', [-psi, C.y])          # frame, nose up for psi > 0
# The 2-DOF balancer is a gimbal: the sagittal axis beta2 on the frame (arm forward for
# beta2 > 0), and the roll axis beta (the thesis' beta) on the gimbal ring, so that
# beta2 = psi can level the roll axis in the wheelie (see docs/wheelie.md).
B1 = F.orientnew('B1', 'Axis', [beta2, F.y])       # gimbal ring: sagittal axis
B2 = B1.orientnew('B2', 'Axis', [beta, B1.x])      # arm: roll axis on the ring
W = C.orientnew('W', 'Axis', [phi, C.y])           # rear wheel

kd = [q[2].diff() - u_theta, q[3].diff() - u_alpha, q[4].diff() - u_psi,
      q[5].diff() - u_phi, q[6].diff() - u_beta, q[7].diff() - u_beta2,
      q[0].diff() - r * u_phi * sp.cos(theta), q[1].diff() - r * u_phi * sp.sin(theta)]
kd_map = sp.solve(kd, [s.diff() for s in q], dict=True)[0]

for frame in (Yf, C, F, B1, B2, W):
    frame.set_ang_vel(N, frame.ang_vel_in(N).subs(kd_map))

O = me.Point('O')
O.set_vel(N, 0)
P = O.locatenew('P', x * N.x + y * N.y)            # rear contact (geometric point)
P.set_vel(N, r * u_phi * Yf.x)
A = P.locatenew('A', r * C.z)                      # rear axle
A.set_vel(N, (P.vel(N) + C.ang_vel_in(N).cross(r * C.z)).simplify())
Gf = A.locatenew('Gf', c_f * F.x + (h_f - r) * F.z)
Gf.v2pt_theory(A, N, F)
J = A.locatenew('J', a_b * F.x + (l - r) * F.z)    # balancer joint
J.v2pt_theory(A, N, F)
Gb = J.locatenew('Gb', h_b * B2.z)
Gb.v2pt_theory(J, N, B2)

wheel = me.RigidBody('wheel', A, W, m_w, (me.inertia(W, I_wd, I_w, I_wd), A))
frame_b = me.RigidBody('frame', Gf, F, m_f, (me.inertia(F, I_fx, I_fy, I_fz), Gf))
arm = me.RigidBody('arm', Gb, B2, m_b, (me.inertia(B2, I_b, I_b, I_bz), Gb))
bodies = [wheel, frame_b, arm]

tau_w = F_r * r
loads = [
    (A, -m_w * g * N.z), (Gf, -m_f * g * N.z), (Gb, -m_b * g * N.z),
    (W, tau_w * C.y + tau_s * N.z), (F, -tau_w * C.y - tau_b2 * F.y),
    (B1, tau_b2 * F.y - tau_b * B1.x), (B2, tau_b * B1.x),
]

kane = me.KanesMethod(N, q_ind=q, u_ind=u, kd_eqs=kd)
fr, frstar = kane.kanes_equations(bodies, loads)
MM = kane.mass_matrix           # MM u' = forcing
forcing = kane.forcing
# The wheel is axisymmetric: its spin angle phi drops out (it appears only as
# sin^2 + cos^2). Setting phi = 0 is therefore exact; check() below verifies it at random phi.
MM = MM.subs(phi, 0)
forcing = forcing.subs(phi, 0)
inputs = [F_r, tau_b, tau_b2, tau_s]
f0 = forcing.subs({s: 0 for s in inputs})
Bin = forcing.jacobian(inputs)
print('input matrix B (generalised forces of F_r, tau_b, tau_b2, tau_s):')
sp.pprint(sp.simplify(Bin))
expected_B = sp.Matrix([[0, 0, 0, 1], [0, 0, 0, 0], [r, 0, 0, 0],
                        [r, 0, 0, sp.sin(alpha)], [0, 1, 0, 0], [0, 0, 1, 0]])
assert sp.simplify(Bin - expected_B) == sp.zeros(6, 4), 'input map differs from docs'

# Energy, momentum and geometry for the checks and the controller.
T = sum(b.kinetic_energy(N) for b in bodies)
T = T.subs(kd_map)
V = g * (m_w * A.pos_from(O).dot(N.z) + m_f * Gf.pos_from(O).dot(N.z)
         + m_b * Gb.pos_from(O).dot(N.z))
m_tot = m_w + m_f + m_b
com = (m_w * A.pos_from(P) + m_f * Gf.pos_from(P) + m_b * Gb.pos_from(P)) / m_tot
com_fwd = com.dot(Yf.x)     # ahead of the rear contact, along the heading
com_lat = com.dot(Yf.y)     # to the left of the contact line
com_up = com.dot(N.z)

# ---- Cross-check: projected Euler-Lagrange equations from the Lagrangian ----------
qdot = sp.symbols('xd yd thd ald psd phd bed b2d')
qs = sp.symbols('X Y TH AL PS PH BE B2')
us = sp.symbols('U0:6')
sub_q = dict(zip(q, qs))
# Kinetic energy in all eight velocities (no constraint): rebuild velocities from q'.
def unconstrained_T():
    N2 = me.ReferenceFrame('N2')
    Y2 = N2.orientnew('Y2', 'Axis', [qs[2], N2.z]); C2 = Y2.orientnew('C2', 'Axis', [qs[3], Y2.x])
    F2 = C2.orientnew('F2', 'Axis', [-qs[4], C2.y]); B12 = F2.orientnew('B12', 'Axis', [qs[7], F2.y])
    B22 = B12.orientnew('B22', 'Axis', [qs[6], B12.x]); W2 = C2.orientnew('W2', 'Axis', [qs[5], C2.y])
    wY = qdot[2] * N2.z; wC = wY + qdot[3] * Y2.x; wF = wC - qdot[4] * C2.y
    wB1 = wF + qdot[7] * F2.y; wB2 = wB1 + qdot[6] * B12.x; wW = wC + qdot[5] * C2.y
    vP = qdot[0] * N2.x + qdot[1] * N2.y
    vA = vP + wC.cross(r * C2.z)
    vGf = vA + wF.cross(c_f * F2.x + (h_f - r) * F2.z)
    vJ = vA + wF.cross(a_b * F2.x + (l - r) * F2.z)
    vGb = vJ + wB2.cross(h_b * B22.z)
    def rot(w, fr_, Ixx, Iyy, Izz):
        return sp.Rational(1, 2) * (Ixx * w.dot(fr_.x)**2 + Iyy * w.dot(fr_.y)**2 + Izz * w.dot(fr_.z)**2)
    T2 = (sp.Rational(1, 2) * (m_w * vA.dot(vA) + m_f * vGf.dot(vGf) + m_b * vGb.dot(vGb))
          + rot(wW, W2, I_wd, I_w, I_wd) + rot(wF, F2, I_fx, I_fy, I_fz) + rot(wB2, B22, I_b, I_b, I_bz))
    return T2
T8 = unconstrained_T()
M8 = sp.hessian(T8, qdot)
V8 = V.subs(sub_q)
dM = [M8.diff(s) for s in qs]
dV = sp.Matrix([V8.diff(s) for s in qs])

def S_of(th):
    S = sp.zeros(8, 6)
    S[0, 3] = r * sp.cos(th); S[1, 3] = r * sp.sin(th)
    for i in range(6):
        S[2 + i, i] = 1
    return S

def check(n=4, tol=1e-9):
    rnd = random.Random(7)
    pv = {s: rnd.uniform(0.1, 1.0) for s in params}
    pv[g] = 9.81
    M8n = sp.lambdify([qs, qdot] + [params], M8, [{'ImmutableDenseMatrix': sp.Matrix}, 'math'])
    dMn = [sp.lambdify([qs] + [params], d, [{'ImmutableDenseMatrix': sp.Matrix}, 'math']) for d in dM]
    dVn = sp.lambdify([qs] + [params], dV, [{'ImmutableDenseMatrix': sp.Matrix}, 'math'])
    MMn = sp.lambdify([qs, us] + [params], MM.subs(sub_q).subs(dict(zip(u, us))), [{'ImmutableDenseMatrix': sp.Matrix}, 'math'])
    f0n = sp.lambdify([qs, us] + [params], f0.subs(sub_q).subs(dict(zip(u, us))), [{'ImmutableDenseMatrix': sp.Matrix}, 'math'])
    Tn = sp.lambdify([qs, us] + [params], T.subs(sub_q).subs(dict(zip(u, us))), [{'ImmutableDenseMatrix': sp.Matrix}, 'math'])
    T8n = sp.lambdify([qs, qdot] + [params], T8, [{'ImmutableDenseMatrix': sp.Matrix}, 'math'])
    P = [pv[s] for s in params]
    worst = 0.0
    for _ in range(n):
        qn = [rnd.uniform(-1, 1) for _ in range(8)]
        un = [rnd.uniform(-1, 1) for _ in range(6)]
        S = S_of(qn[2]).subs(r, pv[r]); S = sp.Matrix(S).evalf()
        qdn = list(S * sp.Matrix(un))
        # S' u: only the x, y rows depend on theta.
        Sdot_u = sp.zeros(8, 1)
        Sdot_u[0] = -pv[r] * sp.sin(qn[2]) * un[0] * un[3]
        Sdot_u[1] = pv[r] * sp.cos(qn[2]) * un[0] * un[3]
        Mq = sp.Matrix(M8n(qn, qdn, P))
        # Christoffel form: c_k = sum_ij (dM_kj/dq_i - 1/2 dM_ij/dq_k) qd_i qd_j
        dMs = [sp.Matrix(f(qn, P)) for f in dMn]
        qv = sp.Matrix(qdn)
        c = sp.zeros(8, 1)
        for k in range(8):
            c[k] = sum((dMs[i] * qv)[k] * qv[i] for i in range(8)) - sp.Rational(1, 2) * (qv.T * dMs[k] * qv)[0]
        # Reduced: S^T M S u' = -S^T (M S' u + c + dV/dq)
        lhs = S.T * Mq * S
        rhs = -S.T * (Mq * Sdot_u + c + sp.Matrix(dVn(qn, P)))
        MMk = sp.Matrix(MMn(qn, un, P)); fk = sp.Matrix(f0n(qn, un, P))
        worst = max(worst, float((lhs - MMk).norm()), float((rhs - fk).norm()))
        worst = max(worst, abs(Tn(qn, un, P) - T8n(qn, qdn, P)))
    print(f'Kane vs projected Euler-Lagrange: worst difference {worst:.3e}')
    assert worst < tol

check()

# ---- Rust code -----------------------------------------------------------------------
def emit(path):
    from sympy.printing.rust import RustCodePrinter

    class Printer(RustCodePrinter):
        # Every number is an f64 literal; integer powers become powi.
        def _print_Integer(self, expr, _type=False):
            return f'{int(expr)}.0_f64'

        # sympy 1.14's Rust printer drops the parentheses of a sum multiplied by a
        # non-integer coefficient ((1/2)*x*(y + z) prints as 0.5*x*y + z): print products
        # here, every factor parenthesised by precedence.
        def _print_Mul(self, expr):
            from sympy.printing.precedence import PRECEDENCE
            c, args = expr.as_coeff_mul()
            sign = ''
            if c < 0:
                sign, c = '-', -c
            factors = [self.parenthesize(a, PRECEDENCE['Mul']) for a in args]
            if c != 1:
                factors.insert(0, f'{float(c)!r}_f64')
            return sign + '*'.join(factors)

        def _print_Rational(self, expr):
            return f'{float(expr)!r}_f64'

        def _print_Pow(self, expr):
            if expr.exp.is_integer:
                n = int(expr.exp)
                base = self.parenthesize(expr.base, 100)
                if n == -1:
                    return f'({base}).recip()'
                return f'({base}).powi({n})'
            return super()._print_Pow(expr)

    printer = Printer({'strict': False})

    def rust_code(e):
        return printer.doprint(e)
    names = {s: sp.Symbol(f'p.{s.name.lower()}') for s in params}
    qmap = {qi: sp.Symbol(f'q[{i}]') for i, qi in enumerate(q)}
    umap = {ui: sp.Symbol(f'u[{i}]') for i, ui in enumerate(u)}
    def prep(e):
        return e.subs(qmap).subs(umap).subs(names)
    def fn(name, doc, outs, args):
        exprs = [prep(e) for e in outs]
        reps, red = sp.cse(exprs, symbols=sp.numbered_symbols('t'), optimizations='basic')
        lines = [f'/// {doc}', '#[allow(unused_variables)]',
                 f'pub(crate) fn {name}({args}) -> [f64; {len(outs)}] {{']
        for s, e in reps:
            lines.append(f'    let {s} = {rust_code(e)};')
        lines.append('    [')
        for e in red:
            lines.append(f'        {rust_code(e)},')
        lines.append('    ]\n}\n')
        return '\n'.join(lines)
    pa = 'p: &Consts, q: &[f64; 8], u: &[f64; 6]'
    out = ['//! Generated by docs/wheelie/derive.py from the Lagrangian of the wheelie plant.',
           '//! Do not edit: change the script and re-run it. Symbols: see `super` docs.',
           '#![allow(clippy::all, unused_parens)]', '',
           'use super::model::Consts;', '']
    out.append(fn('mass_matrix', 'Mass matrix `M(q)` of the reduced equations (row-major 6x6).',
                  list(MM), pa))
    out.append(fn('forcing', 'Forcing without inputs: gravity and velocity terms, `M u\' = f + B w`.',
                  list(f0), pa))
    out.append(fn('energy', 'Kinetic and potential energy `[T, V]`, J.', [T, V], pa))
    out.append(fn('com', 'Centre of mass relative to the rear contact: `[forward, left, up]`, m.',
                  [com_fwd, com_lat, com_up], pa))
    with open(path, 'w') as fh:
        fh.write('\n'.join(out))
    print('wrote', path)

if '--emit' in sys.argv:
    emit(sys.argv[sys.argv.index('--emit') + 1])
