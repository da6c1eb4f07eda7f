/**
 * The message of a write the server refused. A 409 (someone else saved first: the version
 * read is stale; or the record can no longer change) offers Reload, which fetches the record
 * as it is now so that the edit can be made again on it.
 */
import { ApiError, errorMessage } from "../api/errors";

export const isConflict = (error: unknown): boolean => error instanceof ApiError && error.status === 409;

export function SaveError({ error, title, onReload }: { error: unknown; title: string; onReload?: () => void }) {
  if (!error) return null;
  return (
    <div role="alert" className="alert">
      <strong>{title}: </strong>
      {errorMessage(error)}
      {isConflict(error) && onReload && (
        <>
          {" "}
          <button type="button" className="secondary small" onClick={onReload}>
            Reload
          </button>
        </>
      )}
    </div>
  );
}
