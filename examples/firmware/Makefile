# Build the demo against the exported controller (run `seadesign codegen` first, see main.c).
CFLAGS = -std=c99 -Wall -Wextra -Werror -pedantic -O2 -ffp-contract=off

controller_demo: main.c bench_scen.c bench_scen.h
	$(CC) $(CFLAGS) main.c bench_scen.c -lm -o $@

clean:
	rm -f controller_demo
