fn main() {
    afl::fuzz!(|data: &[u8]| flashplan_fuzz::robot_description(data));
}
