// The Bullet tasks' models (models/bullet/*.xml) carry PyBullet's robots as PyBullet's MJCF
// importer reads them. Each rule is checked here against the compiled MuJoCo model with its
// own, independent arithmetic (not models/bullet/generate.py's): masses from 1000 x geom
// volume, the inertia of the bounding box with Bullet's margin, the torques of the Python
// code as gears, time steps, gravity, friction, and no joint damping, springs or armature.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "splinerl/envs/mujoco/noise.h"

namespace splinerl::envs {
namespace {

const std::vector<std::string>& bullet_robots() {
  static const std::vector<std::string> names = {
      "InvertedPendulumBullet", "InvertedDoublePendulumBullet", "InvertedPendulumSwingupBullet",
      "ReacherBullet",          "Walker2DBullet",               "HalfCheetahBullet",
      "AntBullet",              "HopperBullet",                 "HumanoidBullet"};
  return names;
}

const mjModel* model_of(Env& env) { return dynamic_cast<mujoco::NoisyEnv&>(env).inner().model(); }

// Volume of a compiled geom the way BulletMJCFImporter::computeVolume counts it: sphere,
// box, capsule = cylinder + one sphere (MuJoCo's capsule size is radius, half-length).
double importer_volume(const mjModel* m, int g) {
  const double* s = m->geom_size + 3 * g;
  switch (m->geom_type[g]) {
    case mjGEOM_SPHERE: return 4.0 / 3.0 * M_PI * s[0] * s[0] * s[0];
    case mjGEOM_BOX: return 8.0 * s[0] * s[1] * s[2];
    case mjGEOM_CAPSULE: return 4.0 / 3.0 * M_PI * s[0] * s[0] * s[0] + M_PI * s[0] * s[0] * 2.0 * s[1];
    default: ADD_FAILURE() << "unexpected geom type " << m->geom_type[g]; return 0.0;
  }
}

// Bodies whose PyBullet file gives an <inertial mass>: HalfCheetah's feet (10 kg each).
const std::map<std::string, double> kFileMasses = {{"bfoot", 10.0}, {"ffoot", 10.0}};

TEST(BulletModels, BodyMassesAreThousandTimesGeomVolumeUnlessTheFileGivesOne) {
  for (const auto& task : bullet_robots()) {
    auto env = make_env(task);
    const mjModel* m = model_of(*env);
    std::vector<double> volume(m->nbody, 0.0);
    for (int g = 0; g < m->ngeom; ++g) {
      if (m->geom_bodyid[g] > 0) volume[m->geom_bodyid[g]] += importer_volume(m, g);
    }
    for (int b = 1; b < m->nbody; ++b) {
      const std::string name = mj_id2name(m, mjOBJ_BODY, b);
      const double expected = task.rfind("HalfCheetah", 0) == 0 && kFileMasses.count(name)
                                  ? kFileMasses.at(name)
                                  : 1000.0 * volume[b];
      EXPECT_NEAR(m->body_mass[b], expected, 1e-9 * expected) << task << " body " << name;
    }
  }
}

double total_mass(const std::string& task) {
  auto env = make_env(task);
  const mjModel* m = model_of(*env);
  double mass = 0.0;
  for (int b = 1; b < m->nbody; ++b) mass += m->body_mass[b];
  return mass;
}

TEST(BulletModels, TotalMassesAreTheImportersNotGyms) {
  // By hand from PyBullet's files (docs/envs.md): HalfCheetah torso 9.457 + thighs and shins
  // 2.336 + 2.402 + 2.176 + 1.817 + two 10 kg feet; Ant a 0.25 m sphere of 65.45 kg and
  // four legs of 7.832 + 7.832 + 13.518 kg. Gym's HalfCheetah weighs 14 kg (settotalmass).
  EXPECT_NEAR(total_mass("HalfCheetahBullet"), 38.188, 0.001);
  EXPECT_NEAR(total_mass("AntBullet"), 182.176, 0.001);
  EXPECT_NEAR(total_mass("HopperBullet"), 15.820, 0.001);
  EXPECT_NEAR(total_mass("InvertedPendulumBullet"), 10.472 + 5.0185, 0.001);
}

// ---- inertia: btCompoundShape::calculateLocalInertia, the box of the bounding box ----

// Geoms that PyBullet's files give by size rather than fromto (btCapsuleShapeZ, no margin):
// HalfCheetah's head and legs and the pendulum cart. Every other capsule is a fromto
// btMultiSphereShape, whose bounding box carries the 0.04 margin.
const std::set<std::string> kSizedCapsules = {"head", "bthigh", "bshin", "bfoot", "fthigh",
                                              "fshin", "ffoot", "cart"};
constexpr double kBulletMargin = 0.04;  // CONVEX_DISTANCE_MARGIN

std::array<double, 3> box_inertia(double mass, double lx, double ly, double lz) {
  return {mass / 12 * (ly * ly + lz * lz), mass / 12 * (lx * lx + lz * lz), mass / 12 * (lx * lx + ly * ly)};
}

TEST(BulletModels, InertiasAreThoseOfTheBoundingBoxAroundTheCentreOfMass) {
  for (const auto& task : bullet_robots()) {
    auto env = make_env(task);
    const mjModel* m = model_of(*env);
    for (int b = 1; b < m->nbody; ++b) {
      const std::string body = mj_id2name(m, mjOBJ_BODY, b);
      std::vector<int> geoms;
      for (int g = 0; g < m->ngeom; ++g) {
        if (m->geom_bodyid[g] == b) geoms.push_back(g);
      }
      const double* com = m->body_ipos + 3 * b;
      const double mass = m->body_mass[b];
      std::array<double, 3> expected{};
      double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
      bool alone_at_com = false;
      for (int g : geoms) {
        const std::string gname = mj_id2name(m, mjOBJ_GEOM, g) ? mj_id2name(m, mjOBJ_GEOM, g) : "";
        const int type = m->geom_type[g];
        const double* p = m->geom_pos + 3 * g;
        const double* s = m->geom_size + 3 * g;
        double rot[9];
        mju_quat2Mat(rot, m->geom_quat + 4 * g);
        const bool sized = type == mjGEOM_CAPSULE && kSizedCapsules.count(gname);
        const bool fromto = type == mjGEOM_CAPSULE && !sized;
        double half[3] = {0.0, 0.0, 0.0};  // bounds in the body's axes around the geom centre
        for (int i = 0; i < 3; ++i) {
          const double ax = std::abs(rot[3 * i + 2]);  // the geom's z axis, body component i
          if (type == mjGEOM_SPHERE) half[i] = s[0];
          if (type == mjGEOM_BOX) half[i] = std::abs(rot[3 * i]) * s[0] + std::abs(rot[3 * i + 1]) * s[1] + ax * s[2];
          if (fromto) half[i] = ax * s[1] + s[0] + kBulletMargin;  // segment +- r, + margin
          if (sized) half[i] = (std::abs(rot[3 * i]) + std::abs(rot[3 * i + 1])) * s[0] + ax * (s[0] + s[1]);
          lo[i] = std::min(lo[i], p[i] - com[i] - half[i]);
          hi[i] = std::max(hi[i], p[i] - com[i] + half[i]);
        }
        // One shape exactly at the centre of mass: its own formula (URDF2Bullet.cpp).
        if (geoms.size() == 1) {
          const bool at_com = fromto ? (com[0] == 0 && com[1] == 0 && com[2] == 0)
                                     : (p[0] == com[0] && p[1] == com[1] && p[2] == com[2] &&
                                        m->geom_quat[4 * g] == 1.0);
          if (at_com) {
            alone_at_com = true;
            if (type == mjGEOM_SPHERE) {
              expected.fill(0.4 * mass * s[0] * s[0]);
            } else {
              const double margin = fromto ? kBulletMargin : 0.0;  // own bounds have none
              expected = box_inertia(mass, 2 * (half[0] - (fromto ? margin : 0)), 2 * (half[1] - margin),
                                     2 * (half[2] - margin));
            }
          }
        }
      }
      if (!alone_at_com) expected = box_inertia(mass, hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(m->body_inertia[3 * b + k], expected[k], 1e-9 * (expected[k] + 1e-12))
            << task << " body " << body << " axis " << k;
      }
    }
  }
}

TEST(BulletModels, CentresOfMassFollowTheLastGeom) {
  // parseBody sets the inertial origin from each geom in turn: the last fromto midpoint,
  // or the body origin when the last geom has none.
  auto humanoid = make_env("HumanoidBullet");
  const mjModel* h = model_of(*humanoid);
  const double* torso = h->body_ipos + 3 * mj_name2id(h, mjOBJ_BODY, "torso");
  EXPECT_NEAR(torso[0], -0.01, 1e-12);  // uwaist, the third of torso1, head, uwaist
  EXPECT_NEAR(torso[2], -0.12, 1e-12);
  const double* hand = h->body_ipos + 3 * mj_name2id(h, mjOBJ_BODY, "right_lower_arm");
  EXPECT_EQ(hand[0], 0.0);  // the last geom is the hand sphere: the elbow, not the forearm
  const double* foot = h->body_ipos + 3 * mj_name2id(h, mjOBJ_BODY, "right_foot");
  EXPECT_EQ(foot[2], 0.0);  // a sphere 0.1 below... but no fromto: the body origin
  auto hopper = make_env("HopperBullet");
  const mjModel* p = model_of(*hopper);
  EXPECT_NEAR(p->body_ipos[3 * mj_name2id(p, mjOBJ_BODY, "foot")], 0.065, 1e-12);  // (-0.13 + 0.26) / 2
}

// ---- what the Python code supplies ----

struct Drive {
  std::string task;
  std::vector<std::string> joints;  // action order
  std::vector<double> torque;       // for a = 1
};

TEST(BulletModels, GearsAreThePythonTorquesInActionOrder) {
  const double h = 0.41;  // Humanoid: power 0.41 x motor_power
  const std::vector<Drive> drives = {
      {"InvertedPendulumBullet", {"slider"}, {100}},
      {"InvertedDoublePendulumBullet", {"slider"}, {200}},
      {"ReacherBullet", {"joint0", "joint1"}, {0.05, 0.05}},
      {"HopperBullet", {"thigh_joint", "leg_joint", "foot_joint"}, {75, 75, 75}},
      {"Walker2DBullet",
       {"thigh_joint", "leg_joint", "foot_joint", "thigh_left_joint", "leg_left_joint", "foot_left_joint"},
       {40, 40, 12, 40, 40, 12}},
      {"HalfCheetahBullet",
       {"bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"},
       {0.9 * 120, 0.9 * 90, 0.9 * 60, 0.9 * 140, 0.9 * 60, 0.9 * 30}},
      {"AntBullet",
       {"hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3", "hip_4", "ankle_4"},
       std::vector<double>(8, 250.0)},
      {"HumanoidBullet",
       {"abdomen_z", "abdomen_y", "abdomen_x", "right_hip_x", "right_hip_z", "right_hip_y", "right_knee",
        "left_hip_x", "left_hip_z", "left_hip_y", "left_knee", "right_shoulder1", "right_shoulder2",
        "right_elbow", "left_shoulder1", "left_shoulder2", "left_elbow"},
       {h * 100, h * 100, h * 100, h * 100, h * 100, h * 300, h * 200, h * 100, h * 100, h * 300, h * 200,
        h * 75, h * 75, h * 75, h * 75, h * 75, h * 75}},
  };
  for (const auto& d : drives) {
    auto env = make_env(d.task);
    const mjModel* m = model_of(*env);
    ASSERT_EQ(m->nu, static_cast<int>(d.joints.size())) << d.task;
    for (int i = 0; i < m->nu; ++i) {
      EXPECT_EQ(mj_id2name(m, mjOBJ_JOINT, m->actuator_trnid[2 * i]), d.joints[i]) << d.task << " actuator " << i;
      EXPECT_NEAR(m->actuator_gear[6 * i], d.torque[i], 1e-9) << d.task << " " << d.joints[i];
      EXPECT_EQ(m->actuator_ctrlrange[2 * i], -1.0);
      EXPECT_EQ(m->actuator_ctrlrange[2 * i + 1], 1.0);
    }
  }
}

TEST(BulletModels, StepsGravityAndNoJointDampingSpringsOrArmature) {
  for (const auto& task : bullet_robots()) {
    auto env = make_env(task);
    auto& inner = dynamic_cast<mujoco::NoisyEnv&>(*env).inner();
    const mjModel* m = inner.model();
    const bool locomotion = m->nu >= 3;
    EXPECT_DOUBLE_EQ(inner.dt(), 0.0165) << task;
    EXPECT_EQ(inner.frame_skip(), locomotion ? 4 : 1) << task;
    EXPECT_EQ(m->opt.integrator, mjINT_EULER) << task;
    EXPECT_EQ(m->opt.gravity[2], task == "ReacherBullet" ? 0.0 : -9.8) << task;
    for (int i = 0; i < m->nv; ++i) {
      EXPECT_EQ(m->dof_damping[i], 0.0) << task;
      EXPECT_EQ(m->dof_armature[i], 0.0) << task;
    }
    for (int j = 0; j < m->njnt; ++j) EXPECT_EQ(m->jnt_stiffness[j], 0.0) << task;
  }
}

double range_deg(const mjModel* m, const char* joint, int end) {
  const int j = mj_name2id(m, mjOBJ_JOINT, joint);
  EXPECT_GE(j, 0) << joint;
  EXPECT_TRUE(m->jnt_limited[j]) << joint;
  return m->jnt_range[2 * j + end] * 180.0 / M_PI;
}

TEST(BulletModels, JointLimitsFromTheFilesAndUnlimitedHinges) {
  auto ant = make_env("AntBullet");
  const mjModel* a = model_of(*ant);
  EXPECT_NEAR(range_deg(a, "ankle_1", 0), 30, 1e-9);   // PyBullet's file: 30..100, Gym's 30..70
  EXPECT_NEAR(range_deg(a, "ankle_1", 1), 100, 1e-9);
  EXPECT_EQ(a->jnt_type[0], mjJNT_FREE);                // the torso is Bullet's free base
  auto cheetah = make_env("HalfCheetahBullet");
  const mjModel* c = model_of(*cheetah);
  const int ffoot = mj_name2id(c, mjOBJ_JOINT, "ffoot");
  EXPECT_EQ(c->jnt_range[2 * ffoot], -3.1);  // radians in that file
  auto humanoid = make_env("HumanoidBullet");
  EXPECT_NEAR(range_deg(model_of(*humanoid), "right_knee", 0), -160, 1e-9);
  auto swing = make_env("InvertedPendulumSwingupBullet");
  const mjModel* s = model_of(*swing);
  EXPECT_FALSE(s->jnt_limited[mj_name2id(s, mjOBJ_JOINT, "hinge")]);
  auto reacher = make_env("ReacherBullet");
  const mjModel* r = model_of(*reacher);
  EXPECT_FALSE(r->jnt_limited[mj_name2id(r, mjOBJ_JOINT, "joint0")]);
  EXPECT_NEAR(r->jnt_range[2 * mj_name2id(r, mjOBJ_JOINT, "joint1") + 1], 3.0, 1e-12);
}

TEST(BulletModels, FrictionIsTheProductWithTheStadiumFloor) {
  // Bullet multiplies frictions; MuJoCo takes the larger: robot geoms carry file x 0.8,
  // the floor 0. Files: Ant 1.5, the others 0.8.
  const std::map<std::string, double> file = {{"AntBullet", 1.5}, {"HopperBullet", 0.8},
                                              {"Walker2DBullet", 0.8}, {"HalfCheetahBullet", 0.8},
                                              {"HumanoidBullet", 0.8}};
  for (const auto& [task, mu] : file) {
    auto env = make_env(task);
    const mjModel* m = model_of(*env);
    const int floor = mj_name2id(m, mjOBJ_GEOM, "floor");
    ASSERT_GE(floor, 0) << task;
    EXPECT_EQ(m->geom_friction[3 * floor], 0.0) << task;
    for (int g = 0; g < m->ngeom; ++g) {
      if (g != floor) {
        EXPECT_NEAR(m->geom_friction[3 * g], mu * 0.8, 1e-12) << task;
      }
    }
  }
}

TEST(BulletModels, SelfCollisionSkipsEveryAncestor) {
  // URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS: MuJoCo skips the parent; the model
  // excludes the grandparents and beyond, and nothing else.
  auto env = make_env("HumanoidBullet");
  const mjModel* m = model_of(*env);
  std::set<std::pair<int, int>> excluded;
  for (int e = 0; e < m->nexclude; ++e) {
    const int sig = m->exclude_signature[e];  // (body1 + 1) << 16 + body2 + 1
    excluded.insert({(sig >> 16) - 1, (sig & 0xFFFF) - 1});
  }
  int expected = 0;
  for (int b = 1; b < m->nbody; ++b) {
    for (int a = m->body_parentid[m->body_parentid[b]]; a > 0; a = m->body_parentid[a]) {
      ++expected;
      EXPECT_TRUE(excluded.count({std::min(a, b), std::max(a, b)}))
          << mj_id2name(m, mjOBJ_BODY, a) << " - " << mj_id2name(m, mjOBJ_BODY, b);
    }
  }
  EXPECT_EQ(m->nexclude, expected);
  EXPECT_GT(expected, 20);
}

}  // namespace
}  // namespace splinerl::envs
