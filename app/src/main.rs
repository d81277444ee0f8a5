//! The teaching demo. The egui front end lands with the browser-demo issue;
//! until then this entry point lists what the demo will teach.

fn main() {
    for m in tawdi::Method::ALL {
        println!("{:7} {}", m.name(), m.summary());
    }
}
