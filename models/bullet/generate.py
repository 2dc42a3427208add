#!/usr/bin/env python3
"""Writes the MuJoCo models of the *Bullet tasks (models/bullet/*.xml).

Each output is one of PyBullet's robots (pybullet_data/mjcf/*.xml in bulletphysics/bullet3,
read at commit 6c888f4) as PyBullet's MJCF importer turns it into a Bullet multibody
(examples/Importers/ImportMJCFDemo/BulletMJCFImporter.cpp, with URDF2Bullet.cpp and the
Bullet collision shapes it uses), written out again for MuJoCo:

* mass of a body: the mass of its <inertial> when it has one, otherwise 1000 x the volume
  of its geoms (BulletMJCFImporter::parseBody, computeVolume: sphere 4/3 pi r^3, box, capsule
  = cylinder + one sphere, cylinder; density, settotalmass and MuJoCo's own defaults are
  not read);
* centre of mass: the <inertial> pos when given; otherwise the midpoint of the *last*
  fromto capsule/cylinder geom, or the body origin when the last geom has no fromto
  (parseBody sets the inertial origin from each geom in turn, parseGeom's inertialShift);
* inertia: diagonal in the body's axes, that of the solid box spanning the axis-aligned
  bounding box of the body's collision shapes around the centre of mass
  (btCompoundShape::calculateLocalInertia). A fromto capsule is a btMultiSphereShape whose
  bounding box carries Bullet's default collision margin of 0.04 on every side
  (btConvexInternalAabbCachingShape::getAabb); a capsule given by size is a btCapsuleShapeZ
  (no margin); spheres and boxes are exact. A body with a single shape placed exactly at its
  centre of mass uses that shape's own formula instead (URDF2Bullet.cpp: one child with the
  identity transform): a sphere 2/5 m r^2, a capsule the box of its exact bounds;
* joints: type, axis, position and limits (degrees to radians for limited hinges when the
  file's compiler angle is degree); armature, damping, stiffness and springref are ignored,
  so none are written; an unlimited hinge stays unlimited; joint "ref" is ignored;
* a top-level body without a joint becomes the free-floating base (Ant, Humanoid: written
  here with a free joint); a top-level body with joints hangs from a fixed, massless world
  link (the planar walkers, the pendulums, Reacher);
* collision filter: PyBullet compares contype/conaffinity as group/mask with "A's group in
  B's mask or B's group in A's mask" (PhysicsServerCommandProcessor: filter mode
  B3_FILTER_GROUPAMASKB_OR_GROUPBMASKA), MuJoCo's rule, so both are copied; the stadium
  floor is a static object (group 2, mask all but 2); self-collision skips every ancestor
  (URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS, robot_bases.py), written as <exclude> pairs
  for ancestors beyond the parent (MuJoCo already skips the parent);
* friction: Bullet multiplies the two objects' friction (btManifoldResult::
  calculateCombinedFriction), MuJoCo takes the larger, so each robot geom carries
  (its file's lateral friction) x (the floor's 0.8, scene_stadium.py) and the floor 0;
  a body's friction is that of its last geom (parseGeom stores it per link); condim is
  ignored for sliding friction, so every geom has condim 3;
* the task's Python code supplies what the importer drops: gravity 9.8, the time step
  (0.0165 / 4 for locomotion, 0.0165 for the rest), and a motor per actuated joint whose
  gear is the torque for a = 1 (power x power_coef, robot_locomotors.py; 100 N / 200 N on
  the pendulum carts, robot_pendula.py; 0.05 on Reacher's joints, robot_manipulators.py),
  in the order the task applies actions.

Run: python3 models/bullet/generate.py PATH/TO/pybullet_data/mjcf  (writes models/bullet/)
"""

import math
import os
import sys
import xml.etree.ElementTree as ET

DENSITY = 1000.0              # BulletMJCFImporter::parseBody
CONVEX_MARGIN = 0.04          # CONVEX_DISTANCE_MARGIN, btCollisionMargin.h
FLOOR_FRICTION = 0.8          # scene_stadium.py: changeDynamics(lateralFriction=0.8)
FLOOR_CONTACT_MARGIN = 0.02   # gContactBreakingThreshold: Bullet reports contacts within 2 cm
GRAVITY = 9.8                 # scene_abstract.py World / the scenes' gravity argument
LOCOMOTION_SUBSTEP = 0.0165 / 4  # gym_locomotion_envs.py: timestep=0.0165/4, frame_skip=4
SINGLE_STEP = 0.0165             # gym_pendulum_envs.py, gym_manipulator_envs.py

# Per robot: the source file, the output, whether it stands on the stadium floor, gravity,
# time step, and the actuated joints in action order with the torque (N m, or N for a
# slider) of a = 1.
HUMANOID_POWER = 0.41
ROBOTS = {
    "hopper": dict(src="hopper.xml", floor=True, gravity=GRAVITY, timestep=LOCOMOTION_SUBSTEP,
                   motors=[("thigh_joint", 0.75 * 100), ("leg_joint", 0.75 * 100),
                           ("foot_joint", 0.75 * 100)]),
    "walker2d": dict(src="walker2d.xml", floor=True, gravity=GRAVITY, timestep=LOCOMOTION_SUBSTEP,
                     motors=[("thigh_joint", 0.40 * 100), ("leg_joint", 0.40 * 100),
                             ("foot_joint", 0.40 * 30), ("thigh_left_joint", 0.40 * 100),
                             ("leg_left_joint", 0.40 * 100), ("foot_left_joint", 0.40 * 30)]),
    "half_cheetah": dict(src="half_cheetah.xml", floor=True, gravity=GRAVITY,
                         timestep=LOCOMOTION_SUBSTEP,
                         motors=[("bthigh", 0.90 * 120), ("bshin", 0.90 * 90), ("bfoot", 0.90 * 60),
                                 ("fthigh", 0.90 * 140), ("fshin", 0.90 * 60), ("ffoot", 0.90 * 30)]),
    "ant": dict(src="ant.xml", floor=True, gravity=GRAVITY, timestep=LOCOMOTION_SUBSTEP,
                motors=[(j, 2.5 * 100) for j in ["hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3",
                                                 "ankle_3", "hip_4", "ankle_4"]]),
    "humanoid": dict(src="humanoid_symmetric.xml", floor=True, gravity=GRAVITY,
                     timestep=LOCOMOTION_SUBSTEP,
                     motors=[(n, HUMANOID_POWER * p) for n, p in [
                         ("abdomen_z", 100), ("abdomen_y", 100), ("abdomen_x", 100),
                         ("right_hip_x", 100), ("right_hip_z", 100), ("right_hip_y", 300),
                         ("right_knee", 200), ("left_hip_x", 100), ("left_hip_z", 100),
                         ("left_hip_y", 300), ("left_knee", 200), ("right_shoulder1", 75),
                         ("right_shoulder2", 75), ("right_elbow", 75), ("left_shoulder1", 75),
                         ("left_shoulder2", 75), ("left_elbow", 75)]]),
    "inverted_pendulum": dict(src="inverted_pendulum.xml", floor=False, gravity=GRAVITY,
                              timestep=SINGLE_STEP, motors=[("slider", 100.0)]),
    "inverted_double_pendulum": dict(src="inverted_double_pendulum.xml", floor=False,
                                     gravity=GRAVITY, timestep=SINGLE_STEP,
                                     motors=[("slider", 200.0)]),
    "reacher": dict(src="reacher.xml", floor=False, gravity=0.0, timestep=SINGLE_STEP,
                    motors=[("joint0", 0.05), ("joint1", 0.05)]),
}


# ---- small vector and quaternion helpers (quaternions as (w, x, y, z)) ----------------

def vec(text, n):
    v = [float(x) for x in text.split()]
    if len(v) != n:
        raise ValueError("expected %d numbers, got '%s'" % (n, text))
    return v


def normalize(q):
    s = math.sqrt(sum(c * c for c in q))
    return [c / s for c in q]


def quat_to_mat(q):
    w, x, y, z = normalize(q)
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]


def axisangle_to_quat(a):
    axis = normalize(a[:3])
    h = 0.5 * a[3]
    return [math.cos(h)] + [math.sin(h) * c for c in axis]


def num(x):
    return repr(float(x) + 0.0)  # shortest text that reads back as the same double; no "-0"


def fmt(v):
    return " ".join(num(x) for x in v)


# ---- the importer's reading of one geom -------------------------------------------

class Geom:
    def __init__(self, el, defaults):
        self.name = el.get("name")
        self.type = el.get("type", "sphere")
        size = [float(s) for s in el.get("size", "").split()]
        self.size = size
        self.fromto = vec(el.get("fromto"), 6) if el.get("fromto") else None
        self.pos = vec(el.get("pos"), 3) if el.get("pos") else [0.0, 0.0, 0.0]
        self.quat = [1.0, 0.0, 0.0, 0.0]
        if el.get("quat"):
            self.quat = normalize(vec(el.get("quat"), 4))
        if el.get("axisangle"):  # used as radians by the importer whatever compiler angle says
            self.quat = axisangle_to_quat(vec(el.get("axisangle"), 4))
        self.contype = int(el.get("contype", defaults["contype"]))
        self.conaffinity = int(el.get("conaffinity", defaults["conaffinity"]))
        friction = el.get("friction")
        self.friction = float(friction.split()[0]) if friction else defaults["friction"]
        self.rgba = el.get("rgba", defaults.get("rgba"))
        if self.type == "capsule" and self.fromto is None and len(size) < 2:
            raise ValueError("capsule without fromto needs two sizes")

    def check_dynamic(self):
        """Only these shapes occur on PyBullet's robots; refuse anything else."""
        if self.type not in ("sphere", "capsule", "box"):
            raise ValueError("geom type '%s' on a body is not handled" % self.type)

    def radius(self):
        return self.size[0]

    def length(self):  # cylinder part of a capsule
        if self.fromto:
            a, b = self.fromto[:3], self.fromto[3:]
            return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))
        return 2 * self.size[1]

    def volume(self):  # computeVolume
        if self.type == "sphere":
            return 4.0 / 3.0 * math.pi * self.radius() ** 3
        if self.type == "box":
            return 8.0 * self.size[0] * self.size[1] * self.size[2]
        r = self.radius()
        return 4.0 / 3.0 * math.pi * r ** 3 + math.pi * r * r * self.length()

    def inertial_shift(self):  # parseGeom: the fromto midpoint, else the origin
        if self.fromto:
            return [0.5 * (self.fromto[i] + self.fromto[i + 3]) for i in range(3)]
        return [0.0, 0.0, 0.0]

    def local_bounds(self):
        """Bounds of the Bullet shape in the geom's own frame: (centre, half extents, margin)."""
        if self.type == "sphere":
            r = self.radius()
            return [0.0, 0.0, 0.0], [r, r, r], 0.0
        if self.type == "box":
            return [0.0, 0.0, 0.0], list(self.size[:3]), 0.0
        r = self.radius()
        if self.fromto:  # btMultiSphereShape: exact cached bounds, plus the margin in getAabb
            a, b = self.fromto[:3], self.fromto[3:]
            lo = [min(a[i], b[i]) - r for i in range(3)]
            hi = [max(a[i], b[i]) + r for i in range(3)]
            return [0.5 * (lo[i] + hi[i]) for i in range(3)], [0.5 * (hi[i] - lo[i]) for i in range(3)], \
                CONVEX_MARGIN
        return [0.0, 0.0, 0.0], [r, r, r + self.size[1]], 0.0  # btCapsuleShapeZ

    def own_inertia(self, mass):
        """calculateLocalInertia of the shape alone (used when it is the only child at the COM)."""
        if self.type == "sphere":
            i = 0.4 * mass * self.radius() ** 2
            return [i, i, i]
        _, h, _ = self.local_bounds()  # box, capsule Z, multisphere: box of the exact bounds
        lx, ly, lz = (2 * e for e in h)
        return box_inertia(mass, lx, ly, lz)

    def aabb_in_body(self, com):
        """World-axis-aligned bounds, in the body's axes, of the shape placed at pos/quat."""
        centre, half, margin = self.local_bounds()
        rot = quat_to_mat(self.quat)
        c = [self.pos[i] - com[i] + sum(rot[i][k] * centre[k] for k in range(3)) for i in range(3)]
        h = [sum(abs(rot[i][k]) * (half[k] + margin) for k in range(3)) for i in range(3)]
        return [c[i] - h[i] for i in range(3)], [c[i] + h[i] for i in range(3)]

    def at_identity(self, com):
        return all(abs(self.pos[i] - com[i]) == 0.0 for i in range(3)) and self.quat == [1.0, 0.0, 0.0, 0.0]


def box_inertia(mass, lx, ly, lz):
    return [mass / 12.0 * (ly * ly + lz * lz), mass / 12.0 * (lx * lx + lz * lz),
            mass / 12.0 * (lx * lx + ly * ly)]


# ---- one body, read the way parseBody reads it ---------------------------------------

class Body:
    def __init__(self, el, defaults, degrees, parent):
        self.name = el.get("name")
        self.parent = parent
        self.pos = vec(el.get("pos"), 3) if el.get("pos") else [0.0, 0.0, 0.0]
        self.quat = normalize(vec(el.get("quat"), 4)) if el.get("quat") else None
        self.joints, self.geoms, self.children = [], [], []
        mass_defined, mass, com = False, 0.0, [0.0, 0.0, 0.0]
        for child in el:
            tag = child.tag
            if tag == "geom":
                g = Geom(child, defaults)
                g.check_dynamic()
                self.geoms.append(g)
                if not mass_defined:
                    com = g.inertial_shift()
            elif tag == "inertial":
                mass_defined = True
                mass = float(child.get("mass", "0"))
                if child.get("pos"):
                    com = vec(child.get("pos"), 3)
                if child.get("quat"):
                    raise ValueError("inertial quat is not handled")
            elif tag == "joint":
                self.joints.append(self.read_joint(child, defaults, degrees))
            elif tag == "body":
                self.children.append(Body(child, defaults, degrees, self))
            elif tag not in ("site", "light"):
                raise ValueError("body %s: unhandled element <%s>" % (self.name, tag))
        positions = {tuple(j["pos"]) for j in self.joints}
        if len(positions) > 1:
            raise ValueError("body %s: joints at different positions (the importer chains "
                             "them wrongly; not handled)" % self.name)
        if not mass_defined:
            mass = DENSITY * sum(g.volume() for g in self.geoms)
        self.mass, self.com = mass, com
        self.inertia = self.compute_inertia()

    @staticmethod
    def read_joint(el, defaults, degrees):
        jtype = el.get("type", "hinge")
        if jtype not in ("hinge", "slide"):
            raise ValueError("joint type '%s' is not handled" % jtype)
        limited = el.get("limited", defaults["limited"]) == "true"
        rng = None
        if limited:
            lo, hi = vec(el.get("range"), 2)
            if degrees and jtype == "hinge":
                lo, hi = lo * math.pi / 180.0, hi * math.pi / 180.0
            rng = (lo, hi)
        return dict(name=el.get("name"), type=jtype, axis=vec(el.get("axis", "1 0 0"), 3),
                    pos=vec(el.get("pos"), 3) if el.get("pos") else [0.0, 0.0, 0.0], range=rng)

    def compute_inertia(self):
        if self.mass == 0.0 or not self.geoms:
            return [0.0, 0.0, 0.0]
        if len(self.geoms) == 1 and self.geoms[0].at_identity(self.com):
            return self.geoms[0].own_inertia(self.mass)
        lo, hi = [math.inf] * 3, [-math.inf] * 3
        for g in self.geoms:
            a, b = g.aabb_in_body(self.com)
            lo = [min(lo[i], a[i]) for i in range(3)]
            hi = [max(hi[i], b[i]) for i in range(3)]
        return box_inertia(self.mass, *(hi[i] - lo[i] for i in range(3)))

    def walk(self):
        yield self
        for c in self.children:
            yield from c.walk()

    def ancestors(self):
        b = self.parent
        while b is not None:
            yield b
            b = b.parent


def read_defaults(root):
    d = dict(limited="false", contype="1", conaffinity="1", friction=0.5)
    default = root.find("default")
    if default is not None:
        j = default.find("joint")
        if j is not None and j.get("limited"):
            d["limited"] = j.get("limited")
        g = default.find("geom")
        if g is not None:
            for key in ("contype", "conaffinity", "rgba"):
                if g.get(key):
                    d[key] = g.get(key)
            if g.get("friction"):
                d["friction"] = float(g.get("friction").split()[0])
    return d


# ---- writing the MuJoCo file -------------------------------------------------------

def write_body(out, body, indent, free, motors_by_joint, collides):
    pad = " " * indent
    attrs = 'name="%s" pos="%s"' % (body.name, fmt(body.pos))
    if body.quat:
        attrs += ' quat="%s"' % fmt(body.quat)
    out.append('%s<body %s>' % (pad, attrs))
    out.append('%s  <inertial pos="%s" mass="%s" diaginertia="%s"/>'
               % (pad, fmt(body.com), num(body.mass), fmt(body.inertia)))
    if free:
        out.append('%s  <freejoint name="root"/>' % pad)
    for j in body.joints:
        a = 'name="%s" type="%s" axis="%s" pos="%s"' % (j["name"], j["type"], fmt(j["axis"]), fmt(j["pos"]))
        if j["range"]:
            a += ' limited="true" range="%s"' % fmt(j["range"])
        else:
            a += ' limited="false"'
        out.append('%s  <joint %s/>' % (pad, a))
    body_friction = body.geoms[-1].friction if body.geoms else 0.0
    for g in body.geoms:
        a = 'name="%s" type="%s"' % (g.name, g.type) if g.name else 'type="%s"' % g.type
        if g.fromto:
            a += ' size="%s" fromto="%s"' % (num(g.radius()), fmt(g.fromto))
        else:
            a += ' size="%s" pos="%s"' % (fmt(g.size[:3] if g.type == "box" else g.size[:2] if g.type == "capsule" else g.size[:1]), fmt(g.pos))
            if g.quat != [1.0, 0.0, 0.0, 0.0]:
                a += ' quat="%s"' % fmt(g.quat)
        friction = body_friction * (FLOOR_FRICTION if collides else 1.0)
        a += ' contype="%d" conaffinity="%d" friction="%s 0 0"' % (g.contype, g.conaffinity, num(friction))
        if g.rgba:
            a += ' rgba="%s"' % g.rgba
        out.append('%s  <geom %s/>' % (pad, a))
    for c in body.children:
        write_body(out, c, indent + 2, False, motors_by_joint, collides)
    out.append('%s</body>' % pad)


def static_geom(el, defaults):
    g = Geom(el, defaults)
    if g.fromto:
        shape = 'size="%s" fromto="%s"' % (num(g.radius()), fmt(g.fromto))
    else:
        shape = 'size="%s" pos="%s" quat="%s"' % (fmt(g.size), fmt(g.pos), fmt(g.quat))
    return '    <geom name="%s" type="%s" %s contype="0" conaffinity="0" rgba="%s"/>' % (
        g.name, g.type, shape, g.rgba or "0.7 0.7 0.7 1")


def convert(name, spec, src_dir, out_dir):
    path = os.path.join(src_dir, spec["src"])
    root = ET.parse(path).getroot()
    compiler = root.find("compiler")
    degrees = (compiler.get("angle", "degree") if compiler is not None else "degree") == "degree"
    defaults = read_defaults(root)
    world = root.find("worldbody")
    tops = [Body(b, defaults, degrees, None) for b in world.findall("body")]
    collides = spec["floor"]
    lines = ['<!-- %s: PyBullet\'s pybullet_data/mjcf/%s (bulletphysics/bullet3 at 6c888f4) as'
             % (name, spec["src"]),
             '     PyBullet\'s MJCF importer reads it, for MuJoCo. Generated by models/bullet/generate.py;',
             '     see that file and docs/envs.md for every rule. Do not edit by hand. -->',
             '<mujoco model="%s_bullet">' % name,
             '  <compiler angle="radian" coordinate="local" inertiafromgeom="false"/>',
             '  <option timestep="%s" gravity="0 0 %s" integrator="Euler"/>' % (num(spec["timestep"]), num(-spec["gravity"])),
             '  <worldbody>']
    if spec["floor"]:
        lines.append('    <geom name="floor" type="plane" size="100 100 0.1" contype="2" '
                     'conaffinity="2147483645" friction="0 0 0" margin="%g" gap="%g" '
                     'rgba="0.9 0.9 0.9 1"/>' % (FLOOR_CONTACT_MARGIN, FLOOR_CONTACT_MARGIN))
    for g in world.findall("geom"):
        lines.append(static_geom(g, defaults))
    motors = dict(spec["motors"])
    for top in tops:
        write_body(lines, top, 4, free=not top.joints, motors_by_joint=motors, collides=collides)
    lines.append('  </worldbody>')
    excludes = []
    for top in tops:
        for b in top.walk():
            for k, a in enumerate(b.ancestors()):
                if k > 0:  # MuJoCo skips the parent itself
                    excludes.append((a.name, b.name))
    if excludes:
        lines.append('  <contact>')
        for a, b in excludes:
            lines.append('    <exclude body1="%s" body2="%s"/>' % (a, b))
        lines.append('  </contact>')
    lines.append('  <actuator>')
    for joint, torque in spec["motors"]:
        lines.append('    <motor name="%s" joint="%s" gear="%s" ctrllimited="true" ctrlrange="-1 1"/>'
                     % (joint, joint, num(round(torque, 9))))
    lines.append('  </actuator>')
    lines.append('</mujoco>')
    out = os.path.join(out_dir, name + ".xml")
    with open(out, "w") as f:
        f.write("\n".join(lines) + "\n")
    total = sum(b.mass for t in tops for b in t.walk())
    print("%-26s %d bodies, total mass %.4f kg -> %s" % (name, sum(1 for t in tops for _ in t.walk()), total, out))


def main(argv):
    if len(argv) != 2:
        sys.stderr.write(__doc__)
        return 2
    out_dir = os.path.dirname(os.path.abspath(__file__))
    for name, spec in ROBOTS.items():
        convert(name, spec, argv[1], out_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
