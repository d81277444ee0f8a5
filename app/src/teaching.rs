//! Plain-language explanations of each method, with the equation it uses.

use eframe::egui;
use tawdi::Method;

/// A few sentences for a student who has never heard of DART.
pub fn explanation(method: Method) -> &'static str {
    match method {
        Method::BcStar => {
            "Behaviour cloning (BC) fits a network π(s) to the demonstrator's actions. BC* first throws away every \
             demonstration whose achievement is below a threshold, so it copies only the good ones — but it never \
             sees what to do after a mistake, so small errors can grow."
        }
        Method::BcAll => {
            "BC° copies every demonstration with the same weight: good and bad ones get averaged together, \
             and the policy never sees how to recover from its own mistakes."
        }
        Method::DartStar => {
            "DART injects random pushes ε ~ N(0, Σ) into the demonstrator's actions while it demonstrates, so the \
             data shows how to come back after an error. Σ is re-estimated each iteration from how far the learned \
             policy is from the demonstrator. DART* uses only the demonstrations above the threshold."
        }
        Method::DartAll => {
            "DART° is DART on all demonstrations equally. Because good and bad demonstrators disagree, the learned \
             policy differs a lot from both, Σ grows, and the bigger pushes make the demonstrations worse still."
        }
        Method::TawBc => {
            "TAW-BC weights every demonstration by how well it achieved the task, w ∝ exp(R/β): a demonstration \
             β worse in achievement counts e ≈ 2.7 times less. Nothing is thrown away, but bad ones fade. No pushes."
        }
        Method::TawDi => {
            "TAW-DI (the paper's method) combines both ideas: demonstrations are weighted by task achievement, and \
             the injected noise Σ is estimated from the well-weighted demonstrations only, so it stays small and \
             useful instead of growing with the disagreement between good and bad demonstrators."
        }
        Method::Dagger => {
            "DAgger lets the learned policy drive and asks the demonstrators what they would have done in the states \
             it visits. The learner sees its own mistakes, at the price of the demonstrator labelling every state."
        }
    }
}

/// The update the method performs, in the paper's notation.
pub fn equation(method: Method) -> &'static str {
    match method {
        Method::BcStar => "θ = argmin_θ Σ_τ 1[R(τ) ≥ R*] Σ_t ‖π_θ(s_t) − a_t^D‖²        (bc_policy, thresholded)",
        Method::BcAll => "θ = argmin_θ Σ_τ Σ_t ‖π_θ(s_t) − a_t^D‖²        (bc_policy)",
        Method::DartStar | Method::DartAll => {
            "a_t = a_t^D + ε,  ε ~ N(0, Σ_k)\nΣ_{k+1} = 1/(ET) Σ_e Σ_t (π(s_t) − a_t^D)(π(s_t) − a_t^D)ᵀ        (dart_disturbance)\n\
             π = π^{k−1}: the policy before this iteration's data, so Σ is its error on states it has not seen"
        }
        Method::TawBc => {
            "w(τ) = p(o=1|τ) ∝ exp(R(τ)/β)        (distribution_optimality_variable)\nθ = argmin_θ Σ_τ w(τ) Σ_t ‖π_θ(s_t) − a_t^D‖²        (rw_dart_policy, Σ = 0)"
        }
        Method::TawDi => {
            "w(τ) ∝ exp(R(τ)/β)        (distribution_optimality_variable)\n\
             θ = argmin_θ Σ_τ w(τ) Σ_t ‖π_θ(s_t) − a_t^D‖²        (rw_dart_policy)\n\
             Σ̂ = Σ_e w(τ_k^e)/T Σ_t (π(s_t) − a_t^D)(π(s_t) − a_t^D)ᵀ / Σ_e w(τ_k^e)        (loss_dart)\n\
             Σ_{k+1} = λ Σ̂ + (1 − λ) Σ_k,  λ = min(1, w̄_k / w̄): an iteration weighing less than the run's average moves Σ less\n\
             π = π^{k−1}: the policy before this iteration's data, so Σ is its error on states it has not seen"
        }
        Method::Dagger => "a_t = π_θ(s_t),  label a_t^D = π_D(s_t);  θ = argmin_θ Σ_τ Σ_t ‖π_θ(s_t) − a_t^D‖²",
    }
}

/// The teaching panel for one method.
pub fn method_ui(ui: &mut egui::Ui, method: Method) {
    ui.label(egui::RichText::new(method.name()).strong().size(16.0));
    ui.label(method.summary());
    ui.add_space(4.0);
    ui.label(explanation(method));
    ui.add_space(4.0);
    ui.label(egui::RichText::new(equation(method)).monospace().size(11.0));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_method_is_explained_differently() {
        let texts: std::collections::BTreeSet<&str> = Method::ALL.iter().map(|m| explanation(*m)).collect();
        assert_eq!(texts.len(), Method::ALL.len());
        for m in Method::ALL {
            assert!(!equation(m).is_empty());
        }
    }
}
