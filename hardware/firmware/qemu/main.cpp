// The board on QEMU's mps2-an500 (Cortex-M7) with the rig in the loop. The
// same loop as the Arduino build (src/main.cpp), filling the same interfaces:
// bytes from the host link into sma::Board, one sma::ChannelReading per
// channel per conversion, board->outputs() to the switches. Here the UART is
// the host link, SysTick is the ms clock (millis()), and the plant model
// (plant/) is the MAX31865s and the SSRs. Every decision is still in core/.
//
// UART0: the host (protocol v1). UART1: the trace (text; qemu/trace.hpp).
#include <cstdint>
#include <new>

#include "board.hpp"
#include "board_config.hpp"
#include "mps2.hpp"
#include "options.hpp"
#include "plant.hpp"
#include "rtd.hpp"
#include "trace.hpp"
#include "uart.hpp"

using mps2::reg;

namespace {

// SysTick at the loop's rate, 500 Hz: the host's tick, and the plant's. It is
// the firmware's ms clock (millis() on the Arduino boards) in steps of 2 ms;
// bytes from the host also wake the loop, so OUTPUTS still applies on arrival.
constexpr uint32_t TICK_HZ = 500;
constexpr uint32_t MS_PER_TICK = 1000 / TICK_HZ;                 // 2 ms
constexpr uint32_t COUNTS_PER_TICK = mps2::SYSCLK_HZ / TICK_HZ;  // 50000 SysTick counts of 40 ns
constexpr uint32_t NS_PER_COUNT = 1000000000u / mps2::SYSCLK_HZ;  // 40 ns
constexpr uint32_t PLANT_TICK_MS = 2;   // the plant steps at the host loop's 500 Hz (sim's tick_s)
constexpr uint32_t STATS_EVERY_MS = 1000;

qemu_board::Uart host_uart(mps2::UART0_BASE);
qemu_board::Uart trace_uart(mps2::UART1_BASE);
qemu_board::Trace trace(trace_uart);
qemu_board::Options options;

alignas(sma::Board) uint8_t board_storage[sizeof(sma::Board)];
alignas(sma::plant::Plant) uint8_t plant_storage[sizeof(sma::plant::Plant)];
sma::Board* board = nullptr;
sma::plant::Plant* plant = nullptr;  // the MAX31865s and the SSRs

volatile uint32_t ticks_now = 0;  // SysTick interrupts since power-on
uint32_t next_conversion_ms = 0;
uint32_t plant_ms = 0;          // the plant has been stepped up to this time
uint8_t switches = 0;           // what the "SSRs" are doing now
uint32_t last_rx_ms = 0;        // when host bytes were last fed to the board
uint32_t frames_sent = 0;       // for corrupt_every
uint32_t tx_pos = 0;            // byte position within the frame being sent
uint32_t tx_frame_len = 0;

// -- time ---------------------------------------------------------------------

uint32_t ms_now() { return ticks_now * MS_PER_TICK; }

// Emulated time in SysTick counts (40 ns): ticks × 50000 + the counts into this tick.
// Monotonic only under -icount (run-qemu --measure): otherwise a SysTick QEMU
// could not deliver in time is lost while the counter still wraps.
uint64_t now_counts() {
    for (;;) {
        const uint32_t t = ticks_now;
        const uint32_t cvr = reg(mps2::SYST_CVR);
        if (ticks_now == t) return static_cast<uint64_t>(t) * COUNTS_PER_TICK + (COUNTS_PER_TICK - 1u - cvr);
    }
}

uint32_t elapsed_counts(uint64_t start) {
    const uint64_t end = now_counts();
    return end > start ? static_cast<uint32_t>(end - start) : 0u;
}

// -- the plant in place of the converters and the switches ------------------

sma::ChannelReading read_channel(uint8_t ch) {
    sma::ChannelReading r;
    // The MAX31865 in auto-conversion mode: its registers hold the latest code.
    r.rtd_fault = plant->rtd_fault(ch);
    r.T_centi_C = sma::rtd::code_to_centi_C(plant->rtd_code(ch), cfg::RREF_OHM);
    // A joint's encoder on its channel's input; the wires' own strain encoders only if fitted.
    r.encoder_counts = options.has_encoder || plant->joint_on(ch) ? plant->encoder(ch) : 0;
    return r;
}

void write_outputs() { switches = board->outputs(); }

uint32_t plant_counts = 0;  // the plant's share of the pass being timed, SysTick counts

void step_plant(uint32_t now) {
    const uint64_t start = now_counts();
    if (options.open_rtd_ms != 0 && now >= options.open_rtd_ms) plant->open_rtd(0);
    while (static_cast<int32_t>(now - (plant_ms + PLANT_TICK_MS)) >= 0) {
        plant->step(switches);
        plant_ms += PLANT_TICK_MS;
    }
    plant_counts += elapsed_counts(start);
}

// -- the host link -------------------------------------------------------------

void pump_serial_in(uint32_t now) {
    uint8_t buf[64];
    for (;;) {
        const size_t n = host_uart.read(buf, sizeof buf);
        if (n == 0) return;
        board->on_bytes(buf, n, now);
        last_rx_ms = now;
    }
}

// corrupt_every: flip the VER byte of every Nth frame on its way out, so the host must drop it.
uint8_t maybe_corrupt(uint8_t byte) {
    if (tx_pos == 0) ++frames_sent;
    if (tx_pos == 4) tx_frame_len = sma::OVERHEAD + byte;
    const bool corrupt = options.corrupt_every != 0 && tx_pos == 1 && frames_sent % options.corrupt_every == 0;
    ++tx_pos;
    if (tx_pos >= sma::HEADER && tx_pos >= tx_frame_len) {
        tx_pos = 0;
        tx_frame_len = 0;
    }
    return corrupt ? static_cast<uint8_t>(byte ^ 0xFFu) : byte;
}

void pump_serial_out() {
    sma::TxQueue& tx = board->tx();
    while (tx.size() > 0) {
        // One byte at a time: the corruption counts bytes the UART took, never bytes it refused.
        uint8_t byte = tx.data()[0];
        const uint32_t saved_pos = tx_pos, saved_len = tx_frame_len, saved_frames = frames_sent;
        byte = maybe_corrupt(byte);
        if (host_uart.write_some(&byte, 1) == 0) {
            tx_pos = saved_pos;
            tx_frame_len = saved_len;
            frames_sent = saved_frames;
            return;  // the link is full: never block the loop
        }
        tx.consume(1);
    }
}

// -- the loop-load measurement's own host ------------------------------------------
// With loadtest_ms, the firmware is its own host, through the same receive ring
// the UART interrupt fills: HELLO, CONFIG (watchdog 50 ms, trip 95 °C, armed),
// RESET, then one OUTPUTS per 2 ms as the instrument sends them, switching the
// wire on for 40 ms of every 200 ms (the PWM period). Run under -icount (run-qemu
// --measure) it gives the worst loop pass in instructions, deterministically.

uint8_t loadtest_seq = 0;
bool loadtest_started = false;
uint32_t loadtest_next_ms = 0;  // the next OUTPUTS

void loadtest_send(sma::MsgType type, const uint8_t* payload, size_t len) {
    uint8_t frame[sma::MAX_FRAME];
    const size_t n = sma::encode_frame(static_cast<uint8_t>(type), loadtest_seq++, payload, len, frame, sizeof frame);
    host_uart.inject(frame, n);
}

void loadtest_host(uint32_t now) {
    if (!loadtest_started) {
        loadtest_started = true;
        loadtest_next_ms = now;
        loadtest_send(sma::MsgType::HELLO, nullptr, 0);
        sma::ConfigMsg c;
        c.watchdog_ms = sma::DEFAULT_WATCHDOG_MS;
        c.trip_centi_C = sma::DEFAULT_TRIP_CENTI_C;
        c.flags = sma::CONFIG_FLAG_ARM;
        uint8_t payload[sma::ConfigMsg::SIZE];
        loadtest_send(sma::MsgType::CONFIG, payload, c.encode(payload));
        loadtest_send(sma::MsgType::RESET, nullptr, 0);
    }
    if (static_cast<int32_t>(now - loadtest_next_ms) >= 0) {
        loadtest_next_ms += PLANT_TICK_MS;
        sma::OutputsMsg o;
        o.mask = (now % 200u) < 40u ? 0xFFu : 0x00u;
        uint8_t payload[sma::OutputsMsg::SIZE];
        loadtest_send(sma::MsgType::OUTPUTS, payload, o.encode(payload));
    }
}

// -- diagnostics -----------------------------------------------------------------

struct PassStats {
    uint32_t passes = 0;
    uint32_t worst_counts = 0;       // since power-on, the plant included
    uint32_t worst_ms = 0;           // when
    uint32_t worst_fw_counts = 0;    // the firmware's own part: the pass minus the plant model
    uint32_t worst_fw_ms = 0;
    uint32_t worst_plant_counts = 0; // the plant model in one pass (on a real board: none)
    uint32_t window_worst = 0;       // since the last stats line, the plant included
};

PassStats stats;
uint32_t next_stats_ms = STATS_EVERY_MS;
uint8_t traced_mask = 0;
uint8_t traced_state = 0;

void trace_outputs(uint32_t now) {
    const uint8_t state = board->state();
    if (switches == traced_mask && state == traced_state) return;
    traced_mask = switches;
    traced_state = state;
    trace.str("out").u32("ms", now).hex("mask", switches).hex("state", state).u32("rx_ms", last_rx_ms).end();
}

void trace_stats(uint32_t now) {
    if (static_cast<int32_t>(now - next_stats_ms) < 0) return;
    next_stats_ms += STATS_EVERY_MS;
    trace.str("stats")
        .u32("ms", now)
        .u32("passes", stats.passes)
        .u32("worst_pass_ns", stats.worst_counts * NS_PER_COUNT)
        .u32("at_ms", stats.worst_ms)
        .u32("worst_fw_ns", stats.worst_fw_counts * NS_PER_COUNT)
        .u32("fw_at_ms", stats.worst_fw_ms)
        .u32("worst_plant_ns", stats.worst_plant_counts * NS_PER_COUNT)
        .u32("last_s_worst_pass_ns", stats.window_worst * NS_PER_COUNT)
        .u32("tick_ns", COUNTS_PER_TICK * NS_PER_COUNT)
        .u32("rx_errors", board->rx_errors())
        .u32("rx_overflows", host_uart.rx_overflows())
        .u32("tx_dropped", board->tx().dropped())
        .u32("conversions", plant->ticks() / plant->conversion_ticks())
        .end();
    stats.window_worst = 0;
}

bool dwt_counts() {
    reg(mps2::SCB_DEMCR) = reg(mps2::SCB_DEMCR) | (1u << 24);  // TRCENA
    reg(mps2::DWT_CYCCNT) = 0;
    reg(mps2::DWT_CTRL) = reg(mps2::DWT_CTRL) | 1u;  // CYCCNTENA
    const uint32_t a = reg(mps2::DWT_CYCCNT);
    for (volatile int i = 0; i < 100; ++i) {
    }
    return reg(mps2::DWT_CYCCNT) != a;
}

// -- the loop ----------------------------------------------------------------------

void loop_pass() {
    if (options.loadtest_ms != 0) loadtest_host(ms_now());  // the host's work, not timed
    const uint64_t start = now_counts();
    plant_counts = 0;
    const uint32_t now = ms_now();
    pump_serial_in(now);  // OUTPUTS applies the moment it arrives
    board->tick(now);
    write_outputs();
    step_plant(now);
    if (static_cast<int32_t>(now - next_conversion_ms) >= 0) {
        next_conversion_ms += cfg::CONVERSION_PERIOD_MS;
        if (static_cast<int32_t>(now - next_conversion_ms) >= 0) next_conversion_ms = now + cfg::CONVERSION_PERIOD_MS;
        sma::ChannelReading readings[cfg::N_CHANNELS];
        for (uint8_t ch = 0; ch < options.channels; ++ch) readings[ch] = read_channel(ch);
        board->on_conversion(readings, now);
        write_outputs();
    }
    pump_serial_out();
    const uint32_t took = elapsed_counts(start);
    ++stats.passes;
    if (took > stats.worst_counts) {
        stats.worst_counts = took;
        stats.worst_ms = now;
    }
    const uint32_t fw = took - plant_counts;
    if (fw > stats.worst_fw_counts) {
        stats.worst_fw_counts = fw;
        stats.worst_fw_ms = now;
    }
    if (plant_counts > stats.worst_plant_counts) stats.worst_plant_counts = plant_counts;
    if (took > stats.window_worst) stats.window_worst = took;
    trace_outputs(now);  // not timed: diagnostics only
    trace_stats(now);
    trace.pump();
    if (options.loadtest_ms != 0 && now >= options.loadtest_ms) {
        next_stats_ms = now;
        trace_stats(now);
        trace.str("loadtest done").end();
        while (trace.pending()) trace.pump();
        qemu_board::semihosting_exit();
    }
}

}  // namespace

extern "C" void SysTick_Handler() { ticks_now = ticks_now + 1; }
extern "C" void UART0_RX_Handler() { host_uart.on_rx_irq(); }

extern "C" void firmware_main() {
    // Outputs off before anything else can go wrong (there are no pins: switches = 0).
    switches = 0;
    trace_uart.init(460800, false);
    host_uart.init(460800, true);

    static char cmdline[512];
    uint32_t ignored = 0;
    if (qemu_board::semihosting_cmdline(cmdline, sizeof cmdline)) options = qemu_board::parse_options(cmdline, ignored);

    sma::plant::RigParams rig;
    rig.ambient_C = options.ambient_C;
    rig.rtd.noise_C = options.noise_C;
    sma::plant::ConverterThresholds thresholds;
    thresholds.low_code = sma::rtd::ohm_to_code(cfg::RTD_LOW_FAULT_OHM, cfg::RREF_OHM);
    thresholds.high_code = sma::rtd::ohm_to_code(cfg::RTD_HIGH_FAULT_OHM, cfg::RREF_OHM);
    plant = new (plant_storage) sma::plant::Plant(rig, options.channels, options.seed, thresholds);
    for (uint8_t k = 0; k < options.n_joints; ++k) {
        const sma::plant::JointParams& j = options.joints[k];
        sma::plant::JointParams have[sma::plant::MAX_JOINTS];
        for (size_t i = 0; i < plant->n_joints(); ++i) have[i] = plant->joint(i).params();
        const char* why = sma::plant::Plant::joint_error(j, options.channels, have, plant->n_joints());
        if (why != nullptr) {
            ++ignored;  // run-qemu refuses these in words before it starts QEMU
            trace.str("joint refused").u32("index", k).str(why).end();
            continue;
        }
        plant->add_joint(j);
    }

    sma::BoardInfo info;
    info.n_channels = options.channels;
    info.has_encoder = options.has_encoder || plant->n_joints() > 0;  // the joints' encoder inputs
    info.fw_major = cfg::FW_MAJOR;
    info.fw_minor = cfg::FW_MINOR;
    info.conversion_hz = cfg::CONVERSION_HZ;

    const bool dwt = dwt_counts();
    trace.str("boot board=mps2-an500")
        .u32("channels", options.channels)
        .u32("encoder", options.has_encoder ? 1 : 0)
        .u32("seed", options.seed)
        .u32("corrupt_every", options.corrupt_every)
        .u32("open_rtd_ms", options.open_rtd_ms)
        .u32("loadtest_ms", options.loadtest_ms)
        .u32("joints", static_cast<uint32_t>(plant->n_joints()))
        .u32("ignored_options", ignored)
        .u32("dwt_cyccnt", dwt ? 1 : 0)
        .end();
    trace.pump();

    // SysTick from the core clock, one interrupt per 2 ms.
    reg(mps2::SYST_RVR) = COUNTS_PER_TICK - 1u;
    reg(mps2::SYST_CVR) = 0;
    reg(mps2::SYST_CSR) = mps2::SYST_CSR_ENABLE | mps2::SYST_CSR_TICKINT | mps2::SYST_CSR_CLKSOURCE_CPU;
    mps2::enable_irq(mps2::UART0_RX_IRQ);

    const uint32_t now = ms_now();
    board = new (board_storage) sma::Board(info, now);  // the watchdog runs from here
    next_conversion_ms = now + cfg::CONVERSION_PERIOD_MS;
    plant_ms = now;

    uint32_t last_pass_tick = ticks_now - 1u;
    for (;;) {
        // Sleep until the next tick or host bytes; interrupts masked around the
        // check so that one arriving between the check and WFI still wakes it.
        asm volatile("cpsid i" ::: "memory");
        if (ticks_now == last_pass_tick && !host_uart.rx_pending()) asm volatile("wfi");
        asm volatile("cpsie i" ::: "memory");
        last_pass_tick = ticks_now;
        loop_pass();
    }
}
