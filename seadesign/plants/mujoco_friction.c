/* The SEA arm's Stribeck friction excess and Dahl hysteresis as a MuJoCo passive-force plugin
 * (seadesign/plants/mujoco_friction.py builds, loads and configures it, and documents the
 * law; its Python evaluator performs the same IEEE operations in the same order).
 *
 * Per joint i, at every evaluation of the passive forces (RK4: each of a step's 4 stages):
 *
 *   qfrc_passive[rotor i] -= tau_h(qJ - qJ0) + e_m(qJ'),    qfrc_passive[link i] -= e_l(qm'),
 *   e(v) = (Fs - Fc) exp(-(v / vs)^2) tanh(v / v_eps),
 *   tau_h(dq) = s + (tau_h0 - s) exp(-(sigma / tau_max) |dq|),  s = tau_max sign(dq),
 *
 * where (tau_h0, qJ0) are the Dahl state and the rotor angle at the start of the step: the
 * exact solution of tau_h' = sigma (qJ' - |qJ'| tau_h / tau_max) over a monotone increment dq.
 * After every step (``advance``) tau_h0 <- tau_h(qJ - qJ0) and qJ0 <- qJ.
 *
 * State (2n + 1 numbers): tau_h0[n], qJ0[n], on (0: no forces, no advance; the plant's scratch
 * data keeps it 0). Config (space-separated): motor_joints, link_joints (names, n each),
 * motor_friction, link_friction (n triples Fs - Fc, 1 / vs, 1 / v_eps; 0 0 0: none),
 * hysteresis (n pairs tau_max, sigma / tau_max; 0 0: none).
 *
 * Build: cc -O2 -fPIC -shared -ffp-contract=off -I<mujoco>/include -DSEA_PLUGIN_NAME=... */

#define _POSIX_C_SOURCE 200809L /* strtok_r under a strict -std */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#ifndef SEA_PLUGIN_NAME
#define SEA_PLUGIN_NAME "seadesign.sea_friction"
#endif

typedef struct {
  int n;
  int *motor_dof, *link_dof, *motor_qpos;
  double *motor, *link, *hysteresis;  /* 3n, 3n, 2n */
} Params;

static const char* ATTRIBUTES[] = {"motor_joints", "link_joints", "motor_friction",
                                   "link_friction", "hysteresis"};

static int count_words(const char* s) {
  int n = 0, inside = 0;
  for (; s && *s; s++) {
    int space = (*s == ' ' || *s == '\t' || *s == '\n');
    if (!space && !inside) n++;
    inside = !space;
  }
  return n;
}

/* Resolve n hinge names to dof and qpos addresses; 0 on success. */
static int read_joints(const mjModel* m, int instance, const char* key, int n, int* dof,
                       int* qpos) {
  const char* s = mj_getPluginConfig(m, instance, key);
  if (!s) s = "";  /* an empty value may not be stored */
  if (count_words(s) != n) return -1;
  char* buffer = (char*)malloc(strlen(s) + 1);
  if (!buffer) return -1;
  strcpy(buffer, s);
  char* save = NULL;
  int k = 0;
  for (char* t = strtok_r(buffer, " \t\n", &save); t; t = strtok_r(NULL, " \t\n", &save), k++) {
    int j = mj_name2id(m, mjOBJ_JOINT, t);
    if (j < 0 || m->jnt_type[j] != mjJNT_HINGE) {
      free(buffer);
      return -1;
    }
    dof[k] = m->jnt_dofadr[j];
    if (qpos) qpos[k] = m->jnt_qposadr[j];
  }
  free(buffer);
  return k == n ? 0 : -1;
}

static int read_numbers(const mjModel* m, int instance, const char* key, int count, double* out) {
  const char* s = mj_getPluginConfig(m, instance, key);
  if (!s) s = "";
  if (count_words(s) != count) return -1;
  for (int k = 0; k < count; k++) {
    char* end;
    out[k] = strtod(s, &end);
    if (end == s) return -1;
    s = end;
  }
  return 0;
}

static int joint_count(const mjModel* m, int instance) {
  return count_words(mj_getPluginConfig(m, instance, "motor_joints"));
}

static int nstate(const mjModel* m, int instance) {
  return 2 * joint_count(m, instance) + 1;
}

static void free_params(Params* p) {
  if (!p) return;
  free(p->motor_dof);
  free(p->motor);
  free(p);
}

/* One block for the int arrays, one for the doubles (copy duplicates them the same way). */
static Params* alloc_params(int n) {
  Params* p = (Params*)calloc(1, sizeof(Params));
  if (!p) return NULL;
  p->n = n;
  p->motor_dof = (int*)calloc(3 * (size_t)(n > 0 ? n : 1), sizeof(int));
  p->motor = (double*)calloc(8 * (size_t)(n > 0 ? n : 1), sizeof(double));
  if (!p->motor_dof || !p->motor) {
    free_params(p);
    return NULL;
  }
  p->link_dof = p->motor_dof + n;
  p->motor_qpos = p->motor_dof + 2 * n;
  p->link = p->motor + 3 * n;
  p->hysteresis = p->motor + 6 * n;
  return p;
}

static int init(const mjModel* m, mjData* d, int instance) {
  int n = joint_count(m, instance);
  Params* p = alloc_params(n);
  if (!p) return -1;
  if (read_joints(m, instance, "motor_joints", n, p->motor_dof, p->motor_qpos) ||
      read_joints(m, instance, "link_joints", n, p->link_dof, NULL) ||
      read_numbers(m, instance, "motor_friction", 3 * n, p->motor) ||
      read_numbers(m, instance, "link_friction", 3 * n, p->link) ||
      read_numbers(m, instance, "hysteresis", 2 * n, p->hysteresis)) {
    free_params(p);
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)p;
  return 0;
}

static void destroy(mjData* d, int instance) {
  free_params((Params*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  (void)m;
  const Params* s = (const Params*)src->plugin_data[instance];
  Params* p = alloc_params(s->n);
  if (!p) mju_error("sea_friction: out of memory");
  memcpy(p->motor_dof, s->motor_dof, 3 * (size_t)s->n * sizeof(int));
  memcpy(p->motor, s->motor, 8 * (size_t)s->n * sizeof(double));
  dest->plugin_data[instance] = (uintptr_t)p;
}

static void reset(const mjModel* m, mjtNum* state, void* data, int instance) {
  (void)data;
  memset(state, 0, (size_t)nstate(m, instance) * sizeof(mjtNum));
}

static double dahl(double h, double h_max, double rate, double dq) {
  if (dq > 0.0) return h_max + (h - h_max) * exp(-rate * dq);
  if (dq < 0.0) return -h_max + (h + h_max) * exp(rate * dq);
  return h;
}

static double excess(const double* f, double v) {
  double w = v * f[1];
  return f[0] * exp(-w * w) * tanh(v * f[2]);
}

static void compute(const mjModel* m, mjData* d, int instance, int capability) {
  (void)capability;
  const Params* p = (const Params*)d->plugin_data[instance];
  const mjtNum* s = d->plugin_state + m->plugin_stateadr[instance];
  int n = p->n;
  if (s[2 * n] == 0.0) return;
  for (int i = 0; i < n; i++) {
    const double* h = p->hysteresis + 2 * i;
    const double* fm = p->motor + 3 * i;
    const double* fl = p->link + 3 * i;
    double tau = 0.0;
    if (h[0] != 0.0) tau = dahl(s[i], h[0], h[1], d->qpos[p->motor_qpos[i]] - s[n + i]);
    if (fm[0] != 0.0) tau += excess(fm, d->qvel[p->motor_dof[i]]);
    d->qfrc_passive[p->motor_dof[i]] -= tau;
    if (fl[0] != 0.0) d->qfrc_passive[p->link_dof[i]] -= excess(fl, d->qvel[p->link_dof[i]]);
  }
}

static void advance(const mjModel* m, mjData* d, int instance) {
  const Params* p = (const Params*)d->plugin_data[instance];
  mjtNum* s = d->plugin_state + m->plugin_stateadr[instance];
  int n = p->n;
  if (s[2 * n] == 0.0) return;
  for (int i = 0; i < n; i++) {
    const double* h = p->hysteresis + 2 * i;
    double q = d->qpos[p->motor_qpos[i]];
    if (h[0] != 0.0) s[i] = dahl(s[i], h[0], h[1], q - s[n + i]);
    s[n + i] = q;
  }
}

mjPLUGIN_LIB_INIT(sea_friction) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = SEA_PLUGIN_NAME;
  plugin.capabilityflags |= mjPLUGIN_PASSIVE;
  plugin.nattribute = sizeof(ATTRIBUTES) / sizeof(ATTRIBUTES[0]);
  plugin.attributes = ATTRIBUTES;
  plugin.nstate = nstate;
  plugin.init = init;
  plugin.destroy = destroy;
  plugin.copy = copy;
  plugin.reset = reset;
  plugin.compute = compute;
  plugin.advance = advance;
  mjp_registerPlugin(&plugin);
}
