# examples: C programs on the generated library alone (no Python at run time).
#
#   make                      builds ../generated (static library) and the programs in build/
#   make RABBIT=DIR           the generated code elsewhere (a copy of generated/)
#   make CORE=DIR             the closed-loop core elsewhere (a copy of core/)
#   make CFLAGS='-O2 -g'      other flags (passed on to the library build too)
#   make LIBBUILD=DIR BIN=DIR the library's objects and the programs elsewhere (make sanitize)
#
#   build/walker RUN_FILE               the closed loop of a scenario, one line a step
#   build/two_walkers RUN_A RUN_B       two walkers interleaved == each alone
#   build/timing RUN_FILE [REPEATS]     time per control tick, real-time factor
#   build/live_demand RUN_FILE < TABLE  a demand (rows t v dv) set between ticks from outside
#
# RUN_FILE: python -m rabbit.simulate --scenario paper-step --out DIR --export-c step.run

CC ?= cc
CFLAGS ?= -O2 -std=c99 -Wall -Wextra -pedantic
RABBIT ?= ../generated
CORE ?= ../core
LIBBUILD ?= $(RABBIT)/build
LIBRABBIT := $(LIBBUILD)/librabbit.a
BIN ?= build

PROGRAMS := walker two_walkers timing live_demand

.PHONY: all lib clean FORCE

all: $(PROGRAMS:%=$(BIN)/%)

$(LIBRABBIT): FORCE
	$(MAKE) -C $(RABBIT) static CORE=$(abspath $(CORE)) BUILD=$(abspath $(LIBBUILD))

$(BIN):
	mkdir -p $(BIN)

$(BIN)/%.o: %.c run_file.h $(RABBIT)/rabbit.h $(wildcard $(CORE)/*.h) | $(BIN)
	$(CC) $(CPPFLAGS) $(CFLAGS) -I$(RABBIT) -I$(CORE) -c $< -o $@

$(BIN)/%: $(BIN)/%.o $(BIN)/run_file.o $(LIBRABBIT)
	$(CC) $(CFLAGS) $(LDFLAGS) -o $@ $< $(BIN)/run_file.o $(LIBRABBIT) -lm

clean:
	rm -f $(PROGRAMS:%=$(BIN)/%) $(BIN)/*.o
