# examples: C programs on the generated library alone (no Python at run time).
#
#   make                      builds ../generated (static library) and the programs in build/
#   make RABBIT=DIR           the generated code elsewhere (a copy of generated/)
#   make CFLAGS='-O2 -g'      other flags (passed on to the library build too)
#
#   build/embedded_loop GAIT_FILE [--steps N] [--target V]   closed-loop walking, one line a step
#   build/two_walkers GAIT_A V_A GAIT_B V_B [STEPS]         two controllers interleaved == alone
#   build/timing GAIT_FILE [STEPS [TARGET]]                 time per control tick and per call
#
# GAIT_FILE: python -m rabbit.gait export --gait paper > paper.txt

CC ?= cc
CFLAGS ?= -O2 -std=c99 -Wall -Wextra -pedantic
RABBIT ?= ../generated
LIBRABBIT ?= $(RABBIT)/build/librabbit.a
BIN ?= build

PROGRAMS := embedded_loop two_walkers timing

.PHONY: all lib clean FORCE

all: $(PROGRAMS:%=$(BIN)/%)

$(LIBRABBIT): FORCE
	$(MAKE) -C $(RABBIT) static

$(BIN):
	mkdir -p $(BIN)

$(BIN)/walker.o: walker.c walker.h $(RABBIT)/rabbit.h | $(BIN)
	$(CC) $(CPPFLAGS) $(CFLAGS) -I$(RABBIT) -c walker.c -o $@

$(BIN)/%.o: %.c walker.h $(RABBIT)/rabbit.h | $(BIN)
	$(CC) $(CPPFLAGS) $(CFLAGS) -I$(RABBIT) -c $< -o $@

$(BIN)/%: $(BIN)/%.o $(BIN)/walker.o $(LIBRABBIT)
	$(CC) $(CFLAGS) $(LDFLAGS) -o $@ $< $(BIN)/walker.o $(LIBRABBIT) -lm

clean:
	rm -f $(PROGRAMS:%=$(BIN)/%) $(BIN)/*.o
