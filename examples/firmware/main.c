/* A minimal control task around the exported controller, as firmware would run it.
 *
 *   seadesign synth ../../specs/bench_scenarios.yaml -o build
 *   seadesign codegen build/design.json -o . --precision float32
 *   make && ./controller_demo
 *
 * On an MCU, control_tick() is the body of the 2 kHz timer interrupt: read the encoders, form
 * the reference, step the controller, write the torque command. Here a crude stand-in for the
 * joint (a rigid motor-and-link inertia) closes the loop so the program prints something. */
#include <stdio.h>
#include "bench_scen.h"

static bench_scen_state ctrl;

/* Stand-in sensors and drive: one rigid body, 2.85 kg m^2, integrated at the sample time. */
static bench_scen_real angle = 0, rate = 0;

static void read_sensors(bench_scen_real y[4])
{
    y[0] = angle; y[1] = rate;   /* motor angle and velocity */
    y[2] = angle; y[3] = rate;   /* link angle and velocity (rigid stand-in) */
}

static void write_torque(bench_scen_real u)
{
    const bench_scen_real inertia = (bench_scen_real)2.85;
    rate += (u / inertia) * (bench_scen_real)BENCH_SCEN_SAMPLE_TIME;
    angle += rate * (bench_scen_real)BENCH_SCEN_SAMPLE_TIME;
}

static int control_tick(const bench_scen_real target)
{
    bench_scen_real y[4], r[5] = {0, 0, 0, 0, 0}, u[1];
    int flags;
    read_sensors(y);
    r[0] = target;                    /* constant target: derivatives are zero */
    flags = bench_scen_step(&ctrl, y, r, u);
    if (flags & BENCH_SCEN_FLAG_NONFINITE) {
        /* a sensor fault: the controller held its last output; a real drive would alarm */
    }
    write_torque(u[0]);
    return flags;
}

int main(void)
{
    bench_scen_real y[4];
    int k, saturated = 0;
    read_sensors(y);
    bench_scen_reset(&ctrl, y);
    for (k = 0; k < 4000; ++k) {      /* 2 s at 2 kHz */
        saturated += (control_tick((bench_scen_real)0.1) & BENCH_SCEN_FLAG_SATURATED) != 0;
    }
    printf("angle after 2 s: %.6f rad (target 0.1), %d saturated samples\n", (double)angle,
           saturated);
    return 0;
}
