//! Any number of worker threads gives the same results.json, byte for byte,
//! as the serial runs of the research library: a grid's runs and each run's
//! episodes may run anywhere, in any order.

use tawdi::TaskKind;
use tawdi::alg1::Method;
use tawdi::parameter::{EPISODES, EPOCHS, ITERATIONS, TESTS};
use tawdi_research::{JobOutput, Overrides, Protocol, report};
use tawdi_threads::Pool;

fn results_json(p: &Protocol, outputs: &[JobOutput]) -> String {
    let files = report(p, outputs).expect("the report serialises").files;
    files.into_iter().find(|(name, _)| *name == "results.json").expect("a results.json").1
}

fn on_threads(p: &Protocol, threads: usize) -> String {
    let pool = Pool::new(threads).expect("the pool starts");
    assert_eq!(pool.threads(), threads);
    results_json(p, &pool.map(&p.jobs(), |&job| pool.run_output(p, job)))
}

fn serial(p: &Protocol) -> String {
    results_json(p, &p.jobs().into_iter().map(|job| p.run_output(job)).collect::<Vec<_>>())
}

#[test]
fn one_two_and_seven_threads_give_the_serial_results_json_on_reaching() {
    let o = Overrides::new().with(&ITERATIONS, 3).with(&EPISODES, 4).with(&EPOCHS, 4).with(&TESTS, 3);
    // DAgger's collection calls the policy; TAW-DI's the disturbance.
    let p = Protocol::new(TaskKind::Reaching, &o, vec![Method::TawDi, Method::Dagger], vec![0, 1]).unwrap();
    let reference = serial(&p);
    for threads in [1, 2, 7] {
        assert!(on_threads(&p, threads) == reference, "{threads} threads: results.json differs from the serial run's");
    }
    let other = Protocol::new(TaskKind::Reaching, &o, vec![Method::TawDi, Method::Dagger], vec![2, 3]).unwrap();
    assert!(serial(&other) != reference, "the comparison can fail: other seeds, other numbers");
}

#[test]
fn one_two_and_seven_threads_give_the_serial_results_json_on_excavation() {
    // One run (one method, one seed): its episodes are all the parallel work.
    let o = Overrides::new().with(&ITERATIONS, 2).with(&EPISODES, 3).with(&EPOCHS, 2).with(&TESTS, 2);
    let p = Protocol::new(TaskKind::Excavation, &o, vec![Method::TawDi], vec![4]).unwrap();
    let reference = serial(&p);
    for threads in [1, 2, 7] {
        assert!(on_threads(&p, threads) == reference, "{threads} threads: results.json differs from the serial run's");
    }
}
