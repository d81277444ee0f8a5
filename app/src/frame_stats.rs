//! Frame timing, for the fps shown in the top bar and reported in the
//! status: the last [`KEEP`] samples of each series in fixed-size ring
//! buffers (a new sample overwrites the oldest; nothing shifts).

use web_time::Instant;

/// Samples kept per series.
pub const KEEP: usize = 2000;

/// The last `N` values pushed: at most `N` are ever stored, the oldest is
/// overwritten in place.
#[derive(Clone, Debug)]
pub struct Ring<T, const N: usize> {
    items: Vec<T>,
    /// Where the next value goes once the buffer is full (the oldest value).
    next: usize,
}

impl<T, const N: usize> Default for Ring<T, N> {
    fn default() -> Self {
        Self { items: Vec::new(), next: 0 }
    }
}

impl<T: Copy, const N: usize> Ring<T, N> {
    pub fn push(&mut self, value: T) {
        if self.items.len() < N {
            if self.items.capacity() == 0 {
                self.items.reserve_exact(N);
            }
            self.items.push(value);
        } else {
            self.items[self.next] = value;
        }
        self.next = (self.next + 1) % N;
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    pub fn clear(&mut self) {
        self.items.clear();
        self.next = 0;
    }

    /// The values, oldest first.
    pub fn iter(&self) -> impl Iterator<Item = T> + '_ {
        let (newer, older) =
            if self.items.len() < N { (&self.items[..], &[][..]) } else { self.items.split_at(self.next) };
        older.iter().chain(newer).copied()
    }

    /// The values in storage order (for statistics that sort anyway).
    fn unordered(&self) -> &[T] {
        &self.items
    }
}

/// Frame timing: intervals while a run is in progress, and the time the
/// app's own frame code takes.
#[derive(Default)]
pub struct FrameStats {
    last: Option<Instant>,
    /// The previous frame's interval, s.
    pub last_interval: Option<f32>,
    /// Frames drawn.
    pub count: u64,
    /// Ticks of the runner done.
    pub ticks: u64,
    /// Frame intervals (s) while a run was in progress.
    pub run_intervals: Ring<f32, KEEP>,
    /// Time spent in the app's own frame code (a slice of training or
    /// simulation plus the UI layout; not the browser's painting), s.
    work: Ring<f32, KEEP>,
    /// The part of `work` spent training and simulating, s.
    compute: Ring<f32, KEEP>,
    /// `work` of the frames during which a policy was being trained, s.
    training_work: Ring<f32, KEEP>,
}

impl FrameStats {
    /// A frame starts now.
    pub fn tick(&mut self, running: bool) {
        self.tick_at(Instant::now(), running);
    }

    /// A frame starts at `now`.
    pub fn tick_at(&mut self, now: Instant, running: bool) {
        self.last_interval = self.last.map(|last| (now - last).as_secs_f32());
        if let Some(last) = self.last.replace(now)
            && running
        {
            self.run_intervals.push((now - last).as_secs_f32());
        }
        self.count += 1;
    }

    /// fps at the `q`-quantile of frame rates (0.5 = median, 0.05 = the slow frames).
    pub fn fps_percentile(&self, q: f64) -> Option<f64> {
        if self.run_intervals.is_empty() {
            return None;
        }
        let mut v = self.run_intervals.unordered().to_vec();
        v.sort_by(|a, b| b.total_cmp(a));
        let i = ((v.len() - 1) as f64 * q).round() as usize;
        Some(1.0 / v[i].max(1e-6) as f64)
    }

    pub fn fps_median(&self) -> Option<f64> {
        self.fps_percentile(0.5)
    }

    /// A running frame's own code took `seconds`, `compute` of it training
    /// and simulating.
    /// `training`: a policy was being trained meanwhile (in the frame or on
    /// a worker).
    pub fn push_work(&mut self, seconds: f32, compute: f32, training: bool) {
        self.work.push(seconds);
        self.compute.push(compute);
        if training {
            self.training_work.push(seconds);
        }
    }

    fn median_ms(xs: &[f32]) -> Option<f64> {
        Self::quantile_ms(xs, 0.5)
    }

    /// The `q` quantile (nearest rank, upper median) of `xs` in ms.
    fn quantile_ms(xs: &[f32], q: f64) -> Option<f64> {
        if xs.is_empty() {
            return None;
        }
        let mut v = xs.to_vec();
        v.sort_by(f32::total_cmp);
        let i = (((v.len() - 1) as f64 * q).ceil() as usize).min(v.len() - 1);
        Some(1000.0 * v[i] as f64)
    }

    /// The 95th percentile of the app's own frame code, ms.
    pub fn work_ms_p95(&self) -> Option<f64> {
        Self::quantile_ms(self.work.unordered(), 0.95)
    }

    /// The app's own frame code while a policy was being trained: the
    /// median and the 95th percentile, ms.
    pub fn training_work_ms(&self) -> (Option<f64>, Option<f64>) {
        let xs = self.training_work.unordered();
        (Self::quantile_ms(xs, 0.5), Self::quantile_ms(xs, 0.95))
    }

    /// Median time of the app's own frame code, ms.
    pub fn work_ms_median(&self) -> Option<f64> {
        Self::median_ms(self.work.unordered())
    }

    /// Median time of the training and simulation in a frame, ms.
    pub fn compute_ms_median(&self) -> Option<f64> {
        Self::median_ms(self.compute.unordered())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use web_time::Duration;

    #[test]
    fn the_ring_keeps_the_last_n_oldest_first() {
        let mut r: Ring<u32, 3> = Ring::default();
        assert!(r.is_empty());
        assert_eq!(r.iter().collect::<Vec<_>>(), Vec::<u32>::new());
        r.push(1);
        r.push(2);
        assert_eq!(r.iter().collect::<Vec<_>>(), vec![1, 2]);
        r.push(3);
        assert_eq!(r.iter().collect::<Vec<_>>(), vec![1, 2, 3]);
        // Wrap around: the oldest goes, in place.
        r.push(4);
        assert_eq!(r.iter().collect::<Vec<_>>(), vec![2, 3, 4]);
        for x in 5..=10 {
            r.push(x);
        }
        assert_eq!(r.len(), 3);
        assert_eq!(r.iter().collect::<Vec<_>>(), vec![8, 9, 10]);
        assert_eq!(r.items.capacity(), 3, "never grows past N");
        r.clear();
        assert!(r.is_empty());
        r.push(11);
        assert_eq!(r.iter().collect::<Vec<_>>(), vec![11]);
    }

    /// The statistics as they were computed on a `Vec` trimmed with
    /// `remove(0)`: the ring must report the same numbers.
    struct Reference {
        intervals: Vec<f32>,
        work: Vec<f32>,
    }

    impl Reference {
        fn push(v: &mut Vec<f32>, x: f32) {
            if v.len() >= KEEP {
                v.remove(0);
            }
            v.push(x);
        }

        fn fps(&self, q: f64) -> Option<f64> {
            if self.intervals.is_empty() {
                return None;
            }
            let mut v = self.intervals.clone();
            v.sort_by(|a, b| b.total_cmp(a));
            Some(1.0 / v[((v.len() - 1) as f64 * q).round() as usize].max(1e-6) as f64)
        }
    }

    #[test]
    fn statistics_match_the_unbounded_history_trimmed_to_the_last_2000() {
        let mut stats = FrameStats::default();
        let mut reference = Reference { intervals: Vec::new(), work: Vec::new() };
        let start = Instant::now();
        let mut t = start;
        assert_eq!((stats.fps_median(), stats.work_ms_median()), (None, None));
        // 5000 frames of varying length (a slow frame every so often), with a
        // pause in the middle that is not a run interval.
        for n in 0..5000u64 {
            let ms = 10 + (n * 7919 % 23) + if n % 97 == 0 { 80 } else { 0 };
            t += Duration::from_millis(ms);
            let running = !(2100..2200).contains(&n);
            stats.tick_at(t, running);
            if n > 0 && running {
                Reference::push(&mut reference.intervals, (Duration::from_millis(ms)).as_secs_f32());
            }
            let work = (n % 13) as f32 * 1e-3;
            stats.push_work(work, 0.5 * work, false);
            Reference::push(&mut reference.work, work);
            assert_eq!(stats.last_interval, (n > 0).then(|| Duration::from_millis(ms).as_secs_f32()));
        }
        assert_eq!(stats.count, 5000);
        assert_eq!(stats.run_intervals.len(), KEEP);
        assert_eq!(stats.run_intervals.iter().collect::<Vec<_>>(), reference.intervals);
        for q in [0.0, 0.05, 0.5, 0.95, 1.0] {
            assert_eq!(stats.fps_percentile(q), reference.fps(q), "q = {q}");
        }
        assert_eq!(stats.fps_median(), reference.fps(0.5));
        let mut w = reference.work.clone();
        w.sort_by(f32::total_cmp);
        assert_eq!(stats.work_ms_median(), Some(1000.0 * w[w.len() / 2] as f64));
        assert_eq!(stats.compute_ms_median(), Some(1000.0 * (0.5 * w[w.len() / 2]) as f64));
    }
}
