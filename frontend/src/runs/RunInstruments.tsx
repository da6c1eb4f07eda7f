/** The standards a run was measured with and the certificate of each in force then:
 * the run's forward trace (the instrument page has the reverse one). */
import { Link } from "react-router-dom";

import type { Schemas } from "../api/client";
import { kindName } from "../instruments/calibration";

export function RunInstruments({ instruments }: { instruments: readonly Schemas["RunInstrumentRead"][] }) {
  return (
    <section aria-labelledby="run-instruments-heading" className="card">
      <h2 id="run-instruments-heading">Instruments used</h2>
      {instruments.length === 0 ? (
        <p className="muted">
          None recorded: the run has no traceability to reference standards, and its budget uses
          the template's defaults.
        </p>
      ) : (
        <table>
          <caption className="visually-hidden">Instruments used and their certificates in force</caption>
          <thead>
            <tr>
              <th scope="col">Instrument</th>
              <th scope="col">Kind</th>
              <th scope="col">Certificate in force</th>
              <th scope="col">Calibrated</th>
              <th scope="col">Due</th>
            </tr>
          </thead>
          <tbody>
            {instruments.map((instrument) => {
              const certificate = instrument.certificate_in_force;
              return (
                <tr key={instrument.id}>
                  <td>
                    <Link to={`/instruments/${instrument.id}`}>
                      {instrument.make} {instrument.model} {instrument.serial}
                    </Link>
                  </td>
                  <td>{kindName[instrument.kind]}</td>
                  <td>{certificate ? `${certificate.issuer} ${certificate.certificate_number}` : "none on file"}</td>
                  <td>{certificate?.calibration_date ?? "—"}</td>
                  <td>{certificate?.due_date ?? "—"}</td>
                </tr>
              );
            })}
          </tbody>
        </table>
      )}
    </section>
  );
}
