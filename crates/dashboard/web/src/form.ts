// Errors of the API beside the form control of the field they name.

import { ApiError } from "./api";

/**
 * Clears `form`'s field errors, then shows `e` (when given) beside the control of the field
 * it names (`config_toml.ppo.learning_rate` and `overrides[2]` belong to `config_toml` and
 * `overrides`), focusing that control; an error of no field shown goes to `fallback`.
 */
export function showError(form: HTMLElement, e: unknown, fallback: HTMLElement | null): void {
  form.querySelectorAll(".field-error").forEach((el) => (el.textContent = ""));
  form.querySelectorAll("[aria-invalid]").forEach((el) => el.removeAttribute("aria-invalid"));
  if (e === null || e === undefined) return;
  const api = e instanceof ApiError ? e : null;
  const message = api ? `${api.message}${api.status === 401 ? " (set the token at the top right)" : ""}` : String(e);
  const field = api?.field ?? null;
  const target = field ? form.querySelector<HTMLElement>(`[data-error-for="${field.split(/[.[]/)[0]}"]`) : null;
  if (target) {
    target.textContent = `${field}: ${message}`;
    const control = document.getElementById(target.dataset.control ?? "");
    control?.setAttribute("aria-invalid", "true");
    control?.focus();
  } else if (fallback) {
    fallback.textContent = field ? `${field}: ${message}` : message;
  }
}
