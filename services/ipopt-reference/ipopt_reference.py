#!/usr/bin/env python3
"""The IPOPT reference controller: the paper's OCP (eqs. 38-45, Table 5), written in CasADi and
solved to convergence by IPOPT at every tick. hexa flies it beside its own NMPC
(`hexa bench-control --reference ipopt`) on the same scenarios, plant and noise, so the two
controllers are compared as a ratio in one run. Nothing here is hexa code: the model, the
multiple-shooting transcription and the solver are CasADi's and IPOPT's.

The OCP, per tick, for the measured state x0, the last applied command u_prev and the
reference poses r_1..r_N:

    min  sum_{k=1}^{N-1} 1/2 |eta_k - r_k|^2_Qt + 1/2 |eta_N - r_N|^2_QT
         + sum_{k=0}^{N-1} 1/2 |u_k|^2_Qu + rho * sum_{j,k} s_jk
    s.t. x_0 = x0,  x_{k+1} = RK4(x_k, u_k)              (multiple shooting)
         -u_max <= u_k <= u_max,  |u_0 - u_prev| <= du,  |u_{k+1} - u_k| <= du
         |p_k - o_j(t + k t_s)| >= r_j + r_safe - s_jk,  s_jk >= 0   (k = 1..N, every obstacle)

The obstacle rows are the paper's with the true distance (as hexa states them) and soft with
an exact L1 penalty rho, as the paper asks for as future work: under noise a hard row can be
infeasible and IPOPT would then return no command at all. Moving obstacles are predicted at
constant velocity from their stamp. There is no estimator, no margin and no disturbance model:
this is the paper's controller, solved well.

Protocol: one JSON object per line on stdin, one reply per line on stdout.

  setup   {"model": <hexa model file as JSON>, "settings": {horizon, sample_time_s,
           rk4_substeps, pose_weight, terminal_pose_weight, input_weight, input_max,
           input_rate_max, safety_radius_m, slack_penalty}, "obstacle_slots": M}
          -> {"ready": true, "casadi": "<version>"}
  tick    {"t": s, "x": [8], "u_prev": [4], "reference": [[x, y, z, psi] x N],
           "obstacles": [{"position": [3], "velocity": [3], "radius": r, "stamp_s": s|null}]}
          -> {"u": [4], "status": "converged"|"iteration-limit"|"failed", "cost": c,
              "solve_time_s": s, "iterations": n, "max_slack": s, "min_clearance": c}

  instance {"instance": {"model", "settings", "x0", "u_prev", "reference", "obstacles":
           [{"centres": [[3] x N], "required": [N]}], "candidate_u": [[4] x N]}}
          -> {"candidate": {"cost", "shortfall"}, "best": {"start", "cost", "shortfall", "u"},
              "starts": [...]}: one OCP with per-stage required distances (hexa's rows, as
              `hexa solve` reports them) solved from several starts (the candidate plan, the
              last command held, zero, and each side of the obstacle the candidate passes
              closest); the candidate's inputs are evaluated on the same objective.

A malformed line gets {"error": "..."} and the program exits with status 2; a missing CasADi
exits with status 3 and says how to install it (`python3 -m pip install casadi`).
"""

import json
import math
import sys
import time

try:
    import casadi as ca
    import numpy as np
except ImportError as e:  # pragma: no cover - reported to the caller
    sys.stderr.write(
        f"ipopt-reference: {e}; install CasADi (its wheel ships IPOPT): "
        "python3 -m pip install casadi numpy\n"
    )
    sys.exit(3)


def fail(message):
    sys.stdout.write(json.dumps({"error": message}) + "\n")
    sys.stdout.flush()
    sys.exit(2)


def vector(obj, key, n):
    v = obj.get(key)
    if not isinstance(v, list) or len(v) != n:
        fail(f"{key}: expected a list of {n} numbers")
    try:
        out = [float(a) for a in v]
    except (TypeError, ValueError):
        fail(f"{key}: expected numbers")
    if not all(math.isfinite(a) for a in out):
        fail(f"{key}: must be finite")
    return out


def velocity_dynamics(model):
    """mu_dot = f(mu, u) for the model file's dynamics, as a CasADi expression builder."""
    dyn = model["dynamics"]
    kind = dyn.get("kind")
    if kind == "dmdc":
        a = ca.DM(dyn["a"])
        b = ca.DM(dyn["b"])
        return lambda mu, u: ca.mtimes(a, mu) + ca.mtimes(b, u)
    if kind == "euler-lagrange":
        z = [float(v) for v in dyn["zeta"]]
        ga, gb = float(dyn.get("a", 0.0)), float(dyn.get("b", 0.0))
        h = ca.DM(
            [
                [z[0], 0, 0, z[1]],
                [0, z[2], 0, z[3]],
                [0, 0, z[4], 0],
                [gb * z[5], ga * z[6], 0, z[7] * (ga * ga + gb * gb) + z[8]],
            ]
        )
        h_inv = ca.inv(h)

        def accel(mu, u):
            l, m, n, w = mu[0], mu[1], mu[2], mu[3]
            c_mu = ca.vertcat(
                z[9] * l + w * z[10] * m + ga * w * z[11] * w,
                w * z[12] * l + z[13] * m + gb * w * z[14] * w,
                z[15] * n,
                ga * w * z[16] * l + gb * w * z[17] * m + z[18] * w,
            )
            return ca.mtimes(h_inv, u - c_mu)

        return accel
    fail(f"model.dynamics.kind: unknown {kind!r}")


def vehicle_derivative(model):
    """x_dot = [J(psi) mu; f(mu, u)] (paper eq. 3 and the model's velocity dynamics)."""
    kin = model.get("kinematics") or {}
    dx, dy = float(kin.get("dx", 0.0)), float(kin.get("dy", 0.0))
    accel = velocity_dynamics(model)

    def f(x, u):
        psi = x[3]
        mu = x[4:8]
        s, c = ca.sin(psi), ca.cos(psi)
        eta_dot = ca.vertcat(
            c * mu[0] - s * mu[1] - (dx * s + dy * c) * mu[3],
            s * mu[0] + c * mu[1] + (dx * c - dy * s) * mu[3],
            mu[2],
            mu[3],
        )
        return ca.vertcat(eta_dot, accel(mu, u))

    return f


class Reference:
    """The OCP built once as an IPOPT solver with the tick's data as parameters."""

    def __init__(self, setup):
        model = setup.get("model")
        s = setup.get("settings")
        if not isinstance(model, dict) or not isinstance(s, dict):
            fail("setup: expected {model, settings, obstacle_slots}")
        self.n = int(s["horizon"])
        self.ts = float(s["sample_time_s"])
        substeps = int(s.get("rk4_substeps", 1))
        self.m = int(setup.get("obstacle_slots", 8))
        if self.n < 1 or self.ts <= 0 or substeps < 1 or self.m < 0:
            fail("settings: horizon, sample_time_s, rk4_substeps and obstacle_slots must be positive")
        self.u_max = np.array(s["input_max"], dtype=float)
        self.du = np.array(s["input_rate_max"], dtype=float)
        self.r_safe = float(s["safety_radius_m"])
        rho = float(s["slack_penalty"])
        qt, qT, qu = (np.array(s[k], dtype=float) for k in ("pose_weight", "terminal_pose_weight", "input_weight"))
        n, m = self.n, self.m

        f = vehicle_derivative(model)
        xs, us = ca.SX.sym("x", 8), ca.SX.sym("u", 4)
        h = self.ts / substeps
        xn = xs
        for _ in range(substeps):
            k1 = f(xn, us)
            k2 = f(xn + 0.5 * h * k1, us)
            k3 = f(xn + 0.5 * h * k2, us)
            k4 = f(xn + h * k3, us)
            xn = xn + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        step = ca.Function("step", [xs, us], [xn])

        # Decision vector: X (8 x N+1), U (4 x N), S (M x N).
        X = ca.SX.sym("X", 8, n + 1)
        U = ca.SX.sym("U", 4, n)
        S = ca.SX.sym("S", m, n) if m else ca.SX(0, n)
        # Parameters: x0, u_prev, the reference (4 x N), obstacle centres per stage (3M x N), radii.
        P_x0, P_u = ca.SX.sym("x0", 8), ca.SX.sym("u_prev", 4)
        P_ref = ca.SX.sym("ref", 4, n)
        P_obs = ca.SX.sym("obs", 3 * m, n) if m else ca.SX(0, n)
        P_rad = ca.SX.sym("rad", m, n) if m else ca.SX(0, n)

        cost = 0
        g, lbg, ubg = [X[:, 0] - P_x0], [0.0] * 8, [0.0] * 8
        for k in range(n):
            g.append(X[:, k + 1] - step(X[:, k], U[:, k]))
            lbg += [0.0] * 8
            ubg += [0.0] * 8
            prev = P_u if k == 0 else U[:, k - 1]
            g.append(U[:, k] - prev)
            lbg += list(-self.du)
            ubg += list(self.du)
            w = qT if k == n - 1 else qt
            e = X[0:4, k + 1] - P_ref[:, k]
            cost += 0.5 * ca.sum1(ca.DM(w) * e * e)
            cost += 0.5 * ca.sum1(ca.DM(qu) * U[:, k] * U[:, k])
            for j in range(m):
                d = X[0:3, k + 1] - P_obs[3 * j : 3 * j + 3, k]
                dist = ca.sqrt(ca.sumsqr(d) + 1e-12)
                g.append(dist + S[j, k] - P_rad[j, k])
                lbg.append(0.0)
                ubg.append(ca.inf)
                cost += rho * S[j, k]

        self.nx = 8 * (n + 1) + 4 * n + m * n
        w = ca.vertcat(ca.vec(X), ca.vec(U), ca.vec(S))
        p = ca.vertcat(P_x0, P_u, ca.vec(P_ref), ca.vec(P_obs), ca.vec(P_rad))
        nlp = {"x": w, "p": p, "f": cost, "g": ca.vertcat(*g)}
        opts = {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.tol": 1e-8,
            "ipopt.max_iter": 500,
        }
        self.solver = ca.nlpsol("reference", "ipopt", nlp, opts)
        self.cost_fn = ca.Function("cost", [w, p], [cost])
        self.lbg, self.ubg = lbg, ubg
        big = np.inf
        lbx = np.concatenate([np.full(8 * (n + 1), -big), np.tile(-self.u_max, n), np.zeros(m * n)])
        ubx = np.concatenate([np.full(8 * (n + 1), big), np.tile(self.u_max, n), np.full(m * n, big)])
        self.lbx, self.ubx = lbx, ubx
        self.guess = None
        self.step = step
        self.qt, self.qT, self.qu, self.rho = qt, qT, qu, rho

    def parameters(self, x0, u_prev, ref, obs, rad, used):
        """The parameter vector; slots beyond `used` are moved far away with radius 0."""
        obs, rad = obs.copy(), rad.copy()
        for j in range(used, self.m):
            obs[3 * j : 3 * j + 3, :] = (x0[0:3] + 1e4).reshape(3, 1)
            rad[j, :] = 0.0
        return np.concatenate([x0, u_prev, ref.T.ravel(), obs.T.ravel(), rad.T.ravel()])

    def rollout(self, x0, U):
        X = np.zeros((8, self.n + 1))
        X[:, 0] = x0
        for k in range(self.n):
            X[:, k + 1] = np.array(self.step(X[:, k], U[:, k])).ravel()
        return X

    def true_cost(self, x0, U, ref, obs, rad, used):
        """The OCP's objective of the inputs U rolled out from x0, each shortfall its own
        slack (hexa's evaluation of a plan), and the largest shortfall."""
        X = self.rollout(x0, U)
        cost, short = 0.0, 0.0
        for k in range(self.n):
            w = self.qT if k == self.n - 1 else self.qt
            e = X[0:4, k + 1] - ref[:, k]
            cost += 0.5 * float(np.sum(w * e * e)) + 0.5 * float(np.sum(self.qu * U[:, k] ** 2))
            for j in range(used):
                d = float(np.linalg.norm(X[0:3, k + 1] - obs[3 * j : 3 * j + 3, k]))
                sj = max(0.0, rad[j, k] - d)
                short = max(short, sj)
                cost += self.rho * sj
        return cost, short, X

    def solve_from(self, start, p):
        sol = self.solver(x0=start, p=p, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        status = self.solver.stats().get("return_status", "")
        return np.array(sol["x"]).ravel(), status

    def pack(self, X, U, S):
        return np.concatenate([X.T.ravel(), U.T.ravel(), S.T.ravel()])

    def unpack(self, w):
        n, m = self.n, self.m
        X = w[: 8 * (n + 1)].reshape((n + 1, 8)).T
        U = w[8 * (n + 1) : 8 * (n + 1) + 4 * n].reshape((n, 4)).T
        S = w[8 * (n + 1) + 4 * n :].reshape((n, m)).T if m else np.zeros((0, n))
        return X, U, S

    def initial_guess(self, x0, u_prev):
        """The last plan shifted by one stage, or (first tick) a rollout holding u_prev."""
        n, m = self.n, self.m
        if self.guess is None:
            X = np.zeros((8, n + 1))
            X[:, 0] = x0
            u = np.clip(u_prev, -self.u_max, self.u_max)
            for k in range(n):
                X[:, k + 1] = np.array(self.step(X[:, k], u)).ravel()
            U = np.tile(u.reshape(4, 1), (1, n))
            S = np.zeros((m, n))
        else:
            X, U, S = self.unpack(self.guess)
            X = np.hstack([X[:, 1:], X[:, -1:]])
            X[:, 0] = x0
            U = np.hstack([U[:, 1:], U[:, -1:]])
            S = np.hstack([S[:, 1:], S[:, -1:]]) if m else S
        return np.concatenate([X.T.ravel(), U.T.ravel(), S.T.ravel()])

    def tick(self, msg):
        n, m = self.n, self.m
        t = float(msg.get("t", 0.0))
        x0 = np.array(vector(msg, "x", 8))
        u_prev = np.array(vector(msg, "u_prev", 4))
        ref = msg.get("reference")
        if not isinstance(ref, list) or len(ref) != n:
            fail(f"reference: expected {n} poses")
        ref = np.array([vector({"pose": r}, "pose", 4) for r in ref]).T
        prev = x0[3]
        for k in range(n):  # unwrap yaw from the measured yaw, as hexa does
            ref[3, k] = prev + math.remainder(ref[3, k] - prev, 2 * math.pi)
            prev = ref[3, k]
        obstacles = msg.get("obstacles") or []
        centres = []
        for i, o in enumerate(obstacles):
            if not isinstance(o, dict):
                fail(f"obstacles[{i}]: expected an object")
            pos = np.array(vector(o, "position", 3))
            vel = np.array(vector(o, "velocity", 3)) if "velocity" in o else np.zeros(3)
            radius = float(o.get("radius", 0.0))
            if not (math.isfinite(radius) and radius >= 0):
                fail(f"obstacles[{i}].radius: must be finite and >= 0")
            stamp = o.get("stamp_s")
            stamp = t if stamp is None else float(stamp)
            path = np.array([pos + vel * (t + (k + 1) * self.ts - stamp) for k in range(n)]).T
            centres.append((float(np.linalg.norm(pos - x0[0:3])) - radius, path, radius))
        centres.sort(key=lambda c: c[0])  # more obstacles than slots: the nearest
        obs = np.zeros((3 * m, n))
        rad = np.zeros((m, n))
        for j in range(min(m, len(centres))):
            obs[3 * j : 3 * j + 3, :] = centres[j][1]
            rad[j, :] = centres[j][2] + self.r_safe
        p = self.parameters(x0, u_prev, ref, obs, rad, len(centres))

        start = time.perf_counter()
        w, status = self.solve_from(self.initial_guess(x0, u_prev), p)
        elapsed = time.perf_counter() - start
        stats = self.solver.stats()
        if status in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
            outcome = "converged"
        elif status == "Maximum_Iterations_Exceeded":
            outcome = "iteration-limit"
        else:
            outcome = "failed"
        if not np.all(np.isfinite(w)):
            w = self.initial_guess(x0, u_prev)
            outcome = "failed"
        self.guess = w
        X, U, S = self.unpack(w)
        # The command within its bounds and its rate limit from u_prev (IPOPT's interior point
        # may sit a rounding error outside).
        u = np.clip(U[:, 0], np.maximum(-self.u_max, u_prev - self.du), np.minimum(self.u_max, u_prev + self.du))
        clear = math.inf
        for j in range(min(m, len(centres))):
            for k in range(n):
                clear = min(clear, float(np.linalg.norm(X[0:3, k + 1] - obs[3 * j : 3 * j + 3, k])) - rad[j, k])
        return {
            "u": [float(a) for a in u],
            "status": outcome,
            "cost": float(self.cost_fn(w, p)),
            "solve_time_s": elapsed,
            "iterations": int(stats.get("iter_count", 0)),
            "max_slack": max(0.0, float(S.max())) if S.size else 0.0,
            "min_clearance": clear if math.isfinite(clear) else None,
        }


def side_starts(ref_obj, x0, U, obs, rad, used):
    """Starts on each side of the obstacle the plan U passes closest: the path pushed out of
    the sphere to its left, right, top and bottom (relative to the direction of travel)."""
    X = ref_obj.rollout(x0, U)
    n = ref_obj.n
    if used == 0:
        return []
    worst = min(range(used), key=lambda j: min(np.linalg.norm(X[0:3, k + 1] - obs[3 * j : 3 * j + 3, k]) - rad[j, k] for k in range(n)))
    travel = X[0:3, -1] - X[0:3, 0]
    travel = travel / np.linalg.norm(travel) if np.linalg.norm(travel) > 1e-6 else np.array([1.0, 0.0, 0.0])
    up = np.array([0.0, 0.0, 1.0])
    left = np.cross(up, travel)
    left = left / np.linalg.norm(left) if np.linalg.norm(left) > 1e-6 else np.array([0.0, 1.0, 0.0])
    over = np.cross(travel, left)
    starts = []
    for name, direction in (("left", left), ("right", -left), ("over", over), ("under", -over)):
        Xs = X.copy()
        for k in range(n):
            c = obs[3 * worst : 3 * worst + 3, k]
            rel = Xs[0:3, k + 1] - c
            if np.linalg.norm(rel) < rad[worst, k] + 0.3:
                along = float(np.dot(rel, travel))
                Xs[0:3, k + 1] = c + along * travel + direction * (rad[worst, k] + 0.1)
        starts.append((name, Xs))
    return starts


def solve_instance(msg):
    """One OCP instance solved by IPOPT from several starts; the candidate plan (hexa's
    inputs) is evaluated on the same objective."""
    inst = msg["instance"]
    obstacles = inst.get("obstacles") or []
    ref_obj = Reference({"model": inst["model"], "settings": inst["settings"], "obstacle_slots": len(obstacles)})
    n, m = ref_obj.n, ref_obj.m
    x0 = np.array(vector(inst, "x0", 8))
    u_prev = np.array(vector(inst, "u_prev", 4))
    ref = np.array([vector({"pose": r}, "pose", 4) for r in inst["reference"]]).T
    prev = x0[3]
    for k in range(n):
        ref[3, k] = prev + math.remainder(ref[3, k] - prev, 2 * math.pi)
        prev = ref[3, k]
    obs = np.zeros((3 * m, n))
    rad = np.zeros((m, n))
    for j, o in enumerate(obstacles):
        obs[3 * j : 3 * j + 3, :] = np.array(o["centres"], dtype=float).T
        rad[j, :] = np.array(o["required"], dtype=float)
    p = ref_obj.parameters(x0, u_prev, ref, obs, rad, m)
    cand_u = np.array(inst["candidate_u"], dtype=float).T
    cand_cost, cand_short, cand_x = ref_obj.true_cost(x0, cand_u, ref, obs, rad, m)
    hold = np.tile(np.clip(u_prev, -ref_obj.u_max, ref_obj.u_max).reshape(4, 1), (1, n))
    starts = [("candidate", cand_x, cand_u), ("hold", ref_obj.rollout(x0, hold), hold),
              ("zero", ref_obj.rollout(x0, np.zeros((4, n))), np.zeros((4, n)))]
    starts += [(name, Xs, cand_u) for name, Xs in side_starts(ref_obj, x0, cand_u, obs, rad, m)]
    results, best = [], None
    for name, Xs, Us in starts:
        Ss = np.zeros((m, n))
        for j in range(m):
            for k in range(n):
                Ss[j, k] = max(0.0, rad[j, k] - float(np.linalg.norm(Xs[0:3, k + 1] - obs[3 * j : 3 * j + 3, k])))
        w, status = ref_obj.solve_from(ref_obj.pack(Xs, Us, Ss), p)
        ok = status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") and np.all(np.isfinite(w))
        if not ok:
            results.append({"start": name, "status": status})
            continue
        _, U, _ = ref_obj.unpack(w)
        cost, short, _ = ref_obj.true_cost(x0, U, ref, obs, rad, m)
        results.append({"start": name, "status": status, "cost": cost, "shortfall": short})
        if best is None or cost < best["cost"]:
            best = {"start": name, "cost": cost, "shortfall": short, "u": U.T.tolist()}
    return {"candidate": {"cost": cand_cost, "shortfall": cand_short}, "best": best, "starts": results}


def main():
    reference = None
    for line in sys.stdin:
        line = line.strip()
        if not line:
            continue
        try:
            msg = json.loads(line)
        except json.JSONDecodeError as e:
            fail(f"line is not JSON: {e}")
        if not isinstance(msg, dict):
            fail("each line must be a JSON object")
        try:
            if "instance" in msg:
                reply = solve_instance(msg)
            elif reference is None:
                reference = Reference(msg)
                reply = {"ready": True, "casadi": ca.__version__}
            else:
                reply = reference.tick(msg)
        except (KeyError, TypeError, ValueError) as e:
            fail(f"bad {'setup' if reference is None else 'tick'}: {type(e).__name__}: {e}")
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
