// The REST API as the pages use it: the token is entered once, kept in sessionStorage
// (gone with the tab) and sent only as the bearer header, never in a URL.

const TOKEN_KEY = "actuate.token";

export function token(): string | null {
  return sessionStorage.getItem(TOKEN_KEY);
}

export function setToken(value: string | null): void {
  if (value) sessionStorage.setItem(TOKEN_KEY, value);
  else sessionStorage.removeItem(TOKEN_KEY);
  document.dispatchEvent(new CustomEvent("actuate:token"));
}

/** The API's error body: `code`, `message` and the request `field` it is about. */
export class ApiError extends Error {
  constructor(
    readonly status: number,
    readonly code: string,
    message: string,
    readonly field: string | null,
  ) {
    super(message);
  }
}

export function authHeaders(): Record<string, string> {
  const t = token();
  return t ? { Authorization: `Bearer ${t}` } : {};
}

/** `fetch` of `/api/v1{path}` with the token; JSON both ways; errors as `ApiError`. */
export async function api<T>(path: string, init: { method?: string; body?: unknown } = {}): Promise<T> {
  const headers: Record<string, string> = { Accept: "application/json", ...authHeaders() };
  if (init.body !== undefined) headers["Content-Type"] = "application/json";
  const reply = await fetch(`/api/v1${path}`, {
    method: init.method ?? "GET",
    headers,
    body: init.body === undefined ? undefined : JSON.stringify(init.body),
  });
  const text = await reply.text();
  const body = text ? JSON.parse(text) : null;
  if (!reply.ok) {
    throw new ApiError(reply.status, body?.code ?? "unknown", body?.message ?? reply.statusText, body?.field ?? null);
  }
  return body as T;
}
