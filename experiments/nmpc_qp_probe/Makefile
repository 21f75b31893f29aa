# The NMPC QP probe: condensing + DAQP on recorded QPs (see README.md). `make` builds both variants in build/:
#   build/probe         the export's default flags (CFLAGS -O2 for fwctl's own C; DAQP's as in an MPC export)
#   build/probe-native  -O3 -march=native -ffp-contract=fast for everything (fused multiply-adds: -std=c99 turns
#                       their contraction off)
# DAQP's C sources are fwctl's copy (fwctl/export/daqp, DAQP 0.11.0, MIT).
CC ?= cc
DAQP = ../../fwctl/export/daqp
CFLAGS ?= -O2
DAQP_CFLAGS ?= -O3 -fassociative-math -fno-signed-zeros -fno-trapping-math -funroll-loops
NATIVE = -O3 -march=native -ffp-contract=fast
ALL = -std=c99 -Wall -I$(DAQP)/include
SRC = probe.c condense.c ldp.c
DAQP_SRC = $(wildcard $(DAQP)/src/*.c)

# build/probe-fixed(-default): native (the default flags), and the NMPC's dimensions fixed at compile time (N = 20,
# nz = 21, nu = 4, ns = 2)
FIXED = -DCOND_N=20 -DCOND_NZ=21 -DCOND_NU=4 -DCOND_NS=2

all: build/probe build/probe-native build/probe-fixed build/probe-fixed-default

build/probe: $(SRC) condense.h ldp.h $(DAQP_SRC)
	@mkdir -p build/default
	for f in $(DAQP_SRC); do $(CC) $(ALL) $(DAQP_CFLAGS) -c $$f -o build/default/$$(basename $$f .c).o || exit 1; done
	$(CC) $(ALL) $(CFLAGS) $(SRC) build/default/*.o -lm -o $@

build/probe-native: $(SRC) condense.h ldp.h $(DAQP_SRC)
	@mkdir -p build/native
	for f in $(DAQP_SRC); do $(CC) $(ALL) $(DAQP_CFLAGS) $(NATIVE) -c $$f -o build/native/$$(basename $$f .c).o || exit 1; done
	$(CC) $(ALL) $(NATIVE) $(SRC) build/native/*.o -lm -o $@

build/probe-fixed: build/probe-native
	$(CC) $(ALL) $(NATIVE) $(FIXED) $(SRC) build/native/*.o -lm -o $@

build/probe-fixed-default: build/probe
	$(CC) $(ALL) $(CFLAGS) $(FIXED) $(SRC) build/default/*.o -lm -o $@

# the linearization (after linearization.py has written build/lin/<aircraft>/): at the export's LAW_CFLAGS and native
LAW_CFLAGS ?= -O1
lin: build/lin/aerosonde/lin_bench build/lin/aerosonde/lin_bench-native build/lin/cessna172/lin_bench \
     build/lin/cessna172/lin_bench-native

build/lin/%/lin_bench: lin_bench.c build/lin/%/nmpc_prep.c
	$(CC) -std=c99 -Wall $(LAW_CFLAGS) -Ibuild/lin/$* lin_bench.c build/lin/$*/nmpc_prep.c -lm -o $@

build/lin/%/lin_bench-native: lin_bench.c build/lin/%/nmpc_prep.c
	$(CC) -std=c99 -Wall $(NATIVE) -Ibuild/lin/$* lin_bench.c build/lin/$*/nmpc_prep.c -lm -o $@

clean:
	rm -rf build/probe build/probe-native build/probe-fixed build/probe-fixed-default build/default build/native \
		build/lin/*/lin_bench*

.PHONY: all clean lin
