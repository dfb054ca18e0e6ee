// CRC, the shared byte vectors (test/vectors.txt), and the parser's resync rules.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include "helpers.hpp"
#include "protocol.hpp"

using namespace sma;
using namespace sma::test;

namespace {

std::map<std::string, Bytes> load_vectors() {
    std::ifstream in(VECTORS_FILE);
    EXPECT_TRUE(in.good()) << "cannot open " << VECTORS_FILE;
    std::map<std::string, Bytes> out;
    std::string line;
    while (std::getline(in, line)) {
        if (line.empty() || line[0] == '#') continue;
        std::istringstream ls(line);
        std::string name, hex;
        ls >> name;
        Bytes bytes;
        while (ls >> hex) bytes.push_back(static_cast<uint8_t>(std::stoul(hex, nullptr, 16)));
        if (!name.empty()) out[name] = bytes;
    }
    return out;
}

Frame parse_one(const Bytes& bytes) {
    FrameParser p;
    Collector c;
    p.feed(bytes.data(), bytes.size(), c);
    EXPECT_EQ(c.frames.size(), 1u);
    EXPECT_EQ(p.errors(), 0u);
    return c.frames.empty() ? Frame{} : c.frames[0];
}

template <class Msg>
Bytes payload_of(const Msg& m, size_t size) {
    Bytes p(size);
    EXPECT_EQ(m.encode(p.data()), size);
    return p;
}

// What each vector holds, as fields (docs/protocol.md, "Examples").
struct Expected {
    MsgType type;
    uint8_t seq;
    Bytes payload;
};

Expected expected_for(const std::string& name) {
    auto ack = [](MsgType t, AckCode code) {
        AckMsg a;
        a.acked_type = static_cast<uint8_t>(t);
        a.code = code;
        return payload_of(a, AckMsg::SIZE);
    };
    auto outputs = [](uint8_t mask) {
        OutputsMsg o;
        o.mask = mask;
        return payload_of(o, OutputsMsg::SIZE);
    };
    if (name == "hello") return {MsgType::HELLO, 0, {}};
    if (name == "outputs_ch0_ch2") return {MsgType::OUTPUTS, 7, outputs(0x05)};
    if (name == "outputs_all_off") return {MsgType::OUTPUTS, 8, outputs(0x00)};
    if (name == "config_armed") return {MsgType::CONFIG, 1, config_payload(50, 9500, true)};
    if (name == "config_dry_run") return {MsgType::CONFIG, 2, config_payload(50, 9500, false)};
    if (name == "reset") return {MsgType::RESET, 3, {}};
    if (name == "ack_config_ok") return {MsgType::ACK, 1, ack(MsgType::CONFIG, AckCode::OK)};
    if (name == "ack_reset_hot") return {MsgType::ACK, 3, ack(MsgType::RESET, AckCode::REFUSED_HOT)};
    if (name == "hello_reply") {
        HelloReplyMsg h;
        h.protocol = 1;
        h.n_channels = 2;
        h.fw_major = 1;
        h.fw_minor = 0;
        h.conversion_hz = 50;
        h.caps = CAPS_ENCODER;
        return {MsgType::HELLO_REPLY, 0, payload_of(h, HelloReplyMsg::SIZE)};
    }
    if (name == "sample_two_channels") {
        SampleMsg s;
        s.conversion = 258;
        s.state = STATE_ARMED;
        s.outputs_mask = 0x01;
        s.rx_errors = 0;
        s.n_channels = 2;
        s.channels[0] = {4567, 0, -123};
        s.channels[1] = {2200, 0x80, 0};
        return {MsgType::SAMPLE, 9, payload_of(s, s.size())};
    }
    if (name == "sample_watchdog") {
        SampleMsg s;
        s.conversion = 65535;
        s.state = STATE_WATCHDOG_TRIPPED | STATE_ARMED;
        s.outputs_mask = 0;
        s.rx_errors = 3;
        s.n_channels = 1;
        s.channels[0] = {NO_READING, 0, 0};
        return {MsgType::SAMPLE, 10, payload_of(s, s.size())};
    }
    if (name == "sample_four_channels") {  // a 2-joint cannula: the joints' encoders on channels 0 and 1
        SampleMsg s;
        s.conversion = 1000;
        s.state = STATE_ARMED;
        s.outputs_mask = 0x01;
        s.rx_errors = 0;
        s.n_channels = 4;
        s.channels[0] = {4125, 0, 114};
        s.channels[1] = {3050, 0, -57};
        s.channels[2] = {2200, 0, 0};
        s.channels[3] = {2210, 0, 0};
        return {MsgType::SAMPLE, 11, payload_of(s, s.size())};
    }
    if (name == "sample_eight_channels") {  // a 4-joint cannula: every channel, the i32 extremes
        SampleMsg s;
        s.conversion = 40000;
        s.state = STATE_ARMED;
        s.outputs_mask = 0x41;
        s.rx_errors = 1;
        s.n_channels = 8;
        s.channels[0] = {6012, 0, 398};
        s.channels[1] = {2415, 0, -398};
        s.channels[2] = {5530, 0, 114};
        s.channels[3] = {2398, 0, -57};
        s.channels[4] = {2200, 0, 0};
        s.channels[5] = {2200, 0, 0};
        s.channels[6] = {7100, 0, INT32_MIN};
        s.channels[7] = {2205, 0x40, INT32_MAX};
        return {MsgType::SAMPLE, 12, payload_of(s, s.size())};
    }
    ADD_FAILURE() << "vector " << name << " has no expected fields in this test";
    return {MsgType::HELLO, 0, {}};
}

}  // namespace

TEST(Crc, CheckValue) {
    const char* check = "123456789";
    EXPECT_EQ(crc16(reinterpret_cast<const uint8_t*>(check), std::strlen(check)), 0x29B1);
}

TEST(Crc, EmptyIsInit) { EXPECT_EQ(crc16(nullptr, 0), 0xFFFF); }

TEST(Vectors, FileHasEveryExample) {
    const auto v = load_vectors();
    EXPECT_EQ(v.size(), 13u);
    for (const char* name : {"hello", "outputs_ch0_ch2", "outputs_all_off", "config_armed", "config_dry_run", "reset",
                             "ack_config_ok", "ack_reset_hot", "hello_reply", "sample_two_channels", "sample_watchdog",
                             "sample_four_channels", "sample_eight_channels"}) {
        EXPECT_TRUE(v.count(name)) << name;
    }
}

TEST(Vectors, EncodeByteForByte) {
    for (const auto& [name, bytes] : load_vectors()) {
        const Expected e = expected_for(name);
        EXPECT_EQ(frame(e.type, e.seq, e.payload), bytes) << name;
    }
}

TEST(Vectors, ParseBackToFields) {
    for (const auto& [name, bytes] : load_vectors()) {
        SCOPED_TRACE(name);
        const Expected e = expected_for(name);
        const Frame f = parse_one(bytes);
        EXPECT_EQ(f.type, static_cast<uint8_t>(e.type));
        EXPECT_EQ(f.seq, e.seq);
        ASSERT_EQ(f.len, e.payload.size());
        EXPECT_EQ(Bytes(f.payload, f.payload + f.len), e.payload);
    }
}

TEST(Vectors, DecodePayloadFields) {
    auto v = load_vectors();
    ConfigMsg c;
    Frame f = parse_one(v["config_armed"]);
    ASSERT_TRUE(ConfigMsg::decode(f.payload, f.len, c));
    EXPECT_EQ(c.watchdog_ms, 50);
    EXPECT_EQ(c.trip_centi_C, 9500);
    EXPECT_TRUE(c.armed());
    f = parse_one(v["config_dry_run"]);
    ASSERT_TRUE(ConfigMsg::decode(f.payload, f.len, c));
    EXPECT_FALSE(c.armed());

    OutputsMsg o;
    f = parse_one(v["outputs_ch0_ch2"]);
    ASSERT_TRUE(OutputsMsg::decode(f.payload, f.len, o));
    EXPECT_EQ(o.mask, 0x05);

    AckMsg a;
    f = parse_one(v["ack_reset_hot"]);
    ASSERT_TRUE(AckMsg::decode(f.payload, f.len, a));
    EXPECT_EQ(a.acked_type, static_cast<uint8_t>(MsgType::RESET));
    EXPECT_EQ(a.code, AckCode::REFUSED_HOT);

    HelloReplyMsg h;
    f = parse_one(v["hello_reply"]);
    ASSERT_TRUE(HelloReplyMsg::decode(f.payload, f.len, h));
    EXPECT_EQ(h.protocol, 1);
    EXPECT_EQ(h.n_channels, 2);
    EXPECT_EQ(h.fw_major, 1);
    EXPECT_EQ(h.fw_minor, 0);
    EXPECT_EQ(h.conversion_hz, 50);
    EXPECT_EQ(h.caps, CAPS_ENCODER);

    SampleMsg s;
    f = parse_one(v["sample_two_channels"]);
    ASSERT_TRUE(SampleMsg::decode(f.payload, f.len, s));
    EXPECT_EQ(s.conversion, 258);
    EXPECT_EQ(s.state, STATE_ARMED);
    EXPECT_EQ(s.outputs_mask, 0x01);
    EXPECT_EQ(s.rx_errors, 0);
    ASSERT_EQ(s.n_channels, 2);
    EXPECT_EQ(s.channels[0].T_centi_C, 4567);
    EXPECT_EQ(s.channels[0].rtd_fault, 0);
    EXPECT_EQ(s.channels[0].encoder_counts, -123);
    EXPECT_EQ(s.channels[1].T_centi_C, 2200);
    EXPECT_EQ(s.channels[1].rtd_fault, 0x80);
    EXPECT_EQ(s.channels[1].encoder_counts, 0);

    f = parse_one(v["sample_watchdog"]);
    ASSERT_TRUE(SampleMsg::decode(f.payload, f.len, s));
    EXPECT_EQ(s.conversion, 65535);
    EXPECT_EQ(s.state, STATE_WATCHDOG_TRIPPED | STATE_ARMED);
    EXPECT_EQ(s.rx_errors, 3);
    ASSERT_EQ(s.n_channels, 1);
    EXPECT_EQ(s.channels[0].T_centi_C, NO_READING);

    // A cannula's joints read on the channels' encoder fields (docs/protocol.md, "Joints").
    f = parse_one(v["sample_four_channels"]);
    ASSERT_TRUE(SampleMsg::decode(f.payload, f.len, s));
    ASSERT_EQ(s.n_channels, 4);
    EXPECT_EQ(s.conversion, 1000);
    EXPECT_EQ(s.channels[0].T_centi_C, 4125);
    EXPECT_EQ(s.channels[0].encoder_counts, 114);
    EXPECT_EQ(s.channels[1].encoder_counts, -57);
    EXPECT_EQ(s.channels[3].T_centi_C, 2210);

    f = parse_one(v["sample_eight_channels"]);
    ASSERT_EQ(f.len, 61u);
    ASSERT_TRUE(SampleMsg::decode(f.payload, f.len, s));
    ASSERT_EQ(s.n_channels, 8);
    EXPECT_EQ(s.conversion, 40000);
    EXPECT_EQ(s.outputs_mask, 0x41);
    EXPECT_EQ(s.rx_errors, 1);
    EXPECT_EQ(s.channels[0].encoder_counts, 398);
    EXPECT_EQ(s.channels[1].encoder_counts, -398);
    EXPECT_EQ(s.channels[2].encoder_counts, 114);
    EXPECT_EQ(s.channels[3].encoder_counts, -57);
    EXPECT_EQ(s.channels[6].encoder_counts, INT32_MIN);
    EXPECT_EQ(s.channels[7].encoder_counts, INT32_MAX);
    EXPECT_EQ(s.channels[7].rtd_fault, 0x40);
}

TEST(Payloads, DecodeRejectsWrongLength) {
    const uint8_t p[16] = {};
    ConfigMsg c;
    OutputsMsg o;
    AckMsg a;
    HelloReplyMsg h;
    SampleMsg s;
    EXPECT_FALSE(ConfigMsg::decode(p, 4, c));
    EXPECT_FALSE(OutputsMsg::decode(p, 0, o));
    EXPECT_FALSE(AckMsg::decode(p, 3, a));
    EXPECT_FALSE(HelloReplyMsg::decode(p, 6, h));
    EXPECT_FALSE(SampleMsg::decode(p, 4, s));
    EXPECT_FALSE(SampleMsg::decode(p, 13, s));
    EXPECT_TRUE(SampleMsg::decode(p, 5, s));
    EXPECT_EQ(s.n_channels, 0);
}

TEST(Encoder, RejectsOversizeAndShortBuffers) {
    uint8_t payload[MAX_PAYLOAD + 1] = {};
    uint8_t out[MAX_FRAME + 1] = {};
    EXPECT_EQ(encode_frame(1, 0, payload, MAX_PAYLOAD + 1, out, sizeof out), 0u);
    EXPECT_EQ(encode_frame(1, 0, payload, MAX_PAYLOAD, out, MAX_FRAME), MAX_FRAME);
    EXPECT_EQ(encode_frame(1, 0, payload, 3, out, OVERHEAD + 2), 0u);
}

// -- the parser's resync rules ---------------------------------------------

namespace {

struct Parsed {
    std::vector<Frame> frames;
    uint32_t errors;
};

Parsed parse(const Bytes& bytes, bool byte_at_a_time) {
    FrameParser p;
    Collector c;
    if (byte_at_a_time) {
        for (uint8_t b : bytes) p.feed(&b, 1, c);
    } else {
        p.feed(bytes.data(), bytes.size(), c);
    }
    return {c.frames, p.errors()};
}

// The same bytes give the same frames and error count however they are split.
void expect_parse(const Bytes& bytes, const std::vector<uint8_t>& types, uint32_t errors) {
    for (bool split : {false, true}) {
        SCOPED_TRACE(split ? "one byte per feed" : "one feed");
        const Parsed r = parse(bytes, split);
        ASSERT_EQ(r.frames.size(), types.size());
        for (size_t i = 0; i < types.size(); ++i) EXPECT_EQ(r.frames[i].type, types[i]);
        EXPECT_EQ(r.errors, errors);
    }
}

const uint8_t HELLO = static_cast<uint8_t>(MsgType::HELLO);
const uint8_t OUTPUTS = static_cast<uint8_t>(MsgType::OUTPUTS);

}  // namespace

TEST(Parser, BackToBackFrames) {
    expect_parse(concat(frame(MsgType::HELLO, 0), frame(MsgType::OUTPUTS, 1, {0x03})), {HELLO, OUTPUTS}, 0);
}

TEST(Parser, GarbageBeforeAFrameIsOneError) {
    expect_parse(concat({0x00, 0x11, 0x22, 0xFF, 0x01}, frame(MsgType::HELLO, 0)), {HELLO}, 1);
}

TEST(Parser, GarbageOnlyIsOneErrorPerRun) {
    expect_parse({0x01, 0x02, 0x03}, {}, 1);
    // two runs, split by a SOF whose VER is wrong
    expect_parse({0x01, 0x02, SOF, 0x02, 0x03}, {}, 3);
}

TEST(Parser, CorruptedCrcThenGoodFrame) {
    Bytes bad = frame(MsgType::OUTPUTS, 7, {0x05});
    bad.back() ^= 0xFF;
    // the dropped frame, then the run of its remaining bytes: 2, as hardware/protocol.py counts
    expect_parse(concat(bad, frame(MsgType::HELLO, 8)), {HELLO}, 2);
}

TEST(Parser, CorruptedPayloadThenGoodFrame) {
    Bytes bad = frame(MsgType::CONFIG, 1, config_payload(50, 9500, true));
    bad[6] ^= 0x40;
    expect_parse(concat(bad, frame(MsgType::HELLO, 2)), {HELLO}, 2);
}

TEST(Parser, FrameSplitOneByteAtATime) {
    const Bytes f = frame(MsgType::CONFIG, 1, config_payload(50, 9500, true));
    FrameParser p;
    Collector c;
    for (size_t i = 0; i < f.size(); ++i) {
        EXPECT_TRUE(c.frames.empty()) << "frame emitted early at byte " << i;
        p.feed(&f[i], 1, c);
    }
    ASSERT_EQ(c.frames.size(), 1u);
    EXPECT_EQ(c.frames[0].type, static_cast<uint8_t>(MsgType::CONFIG));
    EXPECT_EQ(c.frames[0].seq, 1);
    EXPECT_EQ(Bytes(c.frames[0].payload, c.frames[0].payload + c.frames[0].len), config_payload(50, 9500, true));
    EXPECT_EQ(p.errors(), 0u);
}

TEST(Parser, LenOver64IsDroppedAndFollowingFrameFound) {
    expect_parse(concat({SOF, VERSION, HELLO, 0x00, 65}, frame(MsgType::HELLO, 1)), {HELLO}, 2);
    // LEN 64 is legal
    expect_parse(frame(MsgType::HELLO, 1, Bytes(64, 0xA5)), {HELLO}, 0);
}

TEST(Parser, WrongVersionIsDropped) {
    Bytes v2 = frame(MsgType::HELLO, 0);
    v2[1] = 0x02;  // and a CRC that would be right for it
    const uint16_t crc = crc16(v2.data() + 1, 4);
    v2[5] = crc & 0xFF;
    v2[6] = crc >> 8;
    expect_parse(concat(v2, frame(MsgType::HELLO, 1)), {HELLO}, 2);
}

TEST(Parser, SofInsideGarbageRunIsHuntedFrom) {
    // 0xA5 0xA5: the first is not a frame (VER would be 0xA5), the second starts one
    expect_parse(concat({SOF}, frame(MsgType::HELLO, 3)), {HELLO}, 1);
}

TEST(Parser, FrameHiddenInsideADroppedFramesPayload) {
    // A false start claims 20 payload bytes; a whole real frame sits inside them.
    const Bytes real = frame(MsgType::OUTPUTS, 4, {0x01});
    Bytes bytes = {SOF, VERSION, 0x55, 0x00, 20};
    bytes.insert(bytes.end(), real.begin(), real.end());
    while (bytes.size() < OVERHEAD + 20) bytes.push_back(0x00);
    const Parsed r = parse(bytes, true);
    ASSERT_EQ(r.frames.size(), 1u);
    EXPECT_EQ(r.frames[0].type, OUTPUTS);
    EXPECT_EQ(r.frames[0].seq, 4);
    const Parsed whole = parse(bytes, false);
    EXPECT_EQ(whole.frames.size(), 1u);
    EXPECT_EQ(whole.errors, r.errors);
}

TEST(Parser, ErrorCountKeepsCountingPast255) {
    FrameParser p;
    Collector c;
    const Bytes junk = {SOF, 0x07};  // a bad VER, then the run of what follows: 2 errors each time
    for (int i = 0; i < 200; ++i) p.feed(junk.data(), junk.size(), c);
    EXPECT_EQ(p.errors(), 400u);
}
