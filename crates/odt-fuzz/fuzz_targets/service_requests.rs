#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| odt_fuzz::fuzz(
    data,
    odt_fuzz::targets::service_requests
));
