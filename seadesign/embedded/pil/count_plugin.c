/* QEMU TCG plugin: count the guest instructions executed inside a set of address ranges
   (range=START:END, up to 32: the step function and the kernels it calls) and the number of
   entries at entry=ADDR (the step function). QEMU 7.2 ships no plugin header here, so
   the few API functions used are declared below (plugin API version 1). Exact and repeatable:
   it counts instructions, not time. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <inttypes.h>
typedef uint64_t qemu_plugin_id_t;
typedef struct qemu_info_t qemu_info_t;
struct qemu_plugin_tb; struct qemu_plugin_insn;
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t id, struct qemu_plugin_tb *tb);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t id, void *userdata);
extern void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id, qemu_plugin_vcpu_tb_trans_cb_t cb);
extern size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *tb);
extern struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *tb, size_t idx);
extern uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn *insn);
extern void qemu_plugin_register_vcpu_insn_exec_inline(struct qemu_plugin_insn *insn, enum qemu_plugin_op op, void *ptr, uint64_t imm);
extern void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, qemu_plugin_udata_cb_t cb, void *userdata);
extern void qemu_plugin_outs(const char *string);
__attribute__((visibility("default"))) int qemu_plugin_version = 1;
#define MAX_RANGES 32
static uint64_t lo[MAX_RANGES], hi[MAX_RANGES], entry, insns, calls;
static int n_ranges;
static int counted(uint64_t a) {
    int k;
    for (k = 0; k < n_ranges; ++k) { if (a >= lo[k] && a < hi[k]) { return 1; } }
    return 0;
}
static void tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb) {
    size_t i, n = qemu_plugin_tb_n_insns(tb);
    (void)id;
    for (i = 0; i < n; ++i) {
        struct qemu_plugin_insn *in = qemu_plugin_tb_get_insn(tb, i);
        uint64_t a = qemu_plugin_insn_vaddr(in);
        if (counted(a)) {
            qemu_plugin_register_vcpu_insn_exec_inline(in, QEMU_PLUGIN_INLINE_ADD_U64, &insns, 1);
        }
        if (a == entry) { qemu_plugin_register_vcpu_insn_exec_inline(in, QEMU_PLUGIN_INLINE_ADD_U64, &calls, 1); }
    }
}
static void at_exit(qemu_plugin_id_t id, void *u) {
    char buf[128]; (void)id; (void)u;
    snprintf(buf, sizeof buf, "insns=%" PRIu64 " calls=%" PRIu64 "\n", insns, calls);
    qemu_plugin_outs(buf);
}
__attribute__((visibility("default")))
int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc, char **argv) {
    int i; (void)info;
    for (i = 0; i < argc; ++i) {
        if (strncmp(argv[i], "entry=", 6) == 0) { entry = strtoull(argv[i] + 6, NULL, 0); }
        if (strncmp(argv[i], "range=", 6) == 0) {
            char *sep;
            if (n_ranges == MAX_RANGES) { return 1; } /* refuse rather than undercount */
            lo[n_ranges] = strtoull(argv[i] + 6, &sep, 0);
            if (*sep != ':') { return 1; }
            hi[n_ranges] = strtoull(sep + 1, NULL, 0);
            ++n_ranges;
        }
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, tb_trans);
    qemu_plugin_register_atexit_cb(id, at_exit, NULL);
    return 0;
}
